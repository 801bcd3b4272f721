"""The pieces every stage uses: exit codes and one-line errors, files written atomically,
command-line options, the naming convention, number types (scalar and batched), the
trace, the registries, progress and provenance.
"""
