site_name: cmmg-fmu
site_description: The CMMG bladder model (Cheng et al. 2022) as an FMI 2.0 co-simulation FMU, with a growth and remodelling master
repo_url: https://github.com/cmmg-fmu/cmmg-fmu
docs_dir: docs
site_dir: site
strict: true
extra_css:
  - stylesheets/extra.css
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: indigo
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            docstring_style: sphinx
            heading_level: 3
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Quick start: quickstart.md
  - Command line: cli.md
  - Scenario files: scenarios.md
  - Use the FMU:
      - From fmpy: fmpy.md
      - FMU interface: interface.md
      - In your co-simulation: cosimulation.md
      - FMI, C hosts and SSP: fmi.md
      - C host: c_host.md
      - SSP: ssp.md
      - Engines: engines.md
  - Science:
      - What it reproduces: results.md
      - Reproduction report: reproduction.md
      - The model: model.md
      - Calibrate your own data: calibration.md
      - Human urodynamics: urodynamics.md
      - Sweeps and sensitivity: sweeps.md
  - Engineering:
      - Reliability: reliability.md
      - Testing: testing.md
      - Performance: performance.md
      - Layout: layout.md
  - Python API: api.md
