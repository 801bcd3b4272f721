site_name: ddmr_mj
site_description: A MuJoCo study of an adaptive-LQR and EKF skid-steer robot (HBE-RoboCar)
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
hooks:
  - tools/docs_hooks.py
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            separate_signature: true
            show_signature_annotations: true
nav:
  - Home: index.md
  - Python API: python.md
  - API reference: api.md
  - Command line: cli.md
  - The study:
      - Results: study.md
      - The paper's figures: results.md
      - Assumptions: assumptions.md
      - Ground truth: ground_truth.md
      - Innovation gates: gates.md
      - The gyro's calibration: gyro_calibration.md
  - Your robot: robots.md
  - The recording: recording.md
  - Engineering:
      - Design: design.md
      - Reliability: reliability.md
      - Speed: speed.md
      - Distributed studies: distributed.md
      - Testing: testing.md
      - Hand-written mutation: mutation.md
      - Hostile inputs: hostile_sweep.md
