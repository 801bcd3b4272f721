"""What a run writes and shows: the Rerun recording and its layout, the viewer, the
figures, the live stream.
"""
