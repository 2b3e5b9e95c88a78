# The documentation site (issue #34): `mkdocs build --strict` (tests/test_site.py runs it).
# A new page docs/<topic>.md needs one line under "Topics" below.
site_name: ffsms-drake
site_description: Simulation and model predictive control of free-floating space manipulators, on Drake
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  *.py
  __pycache__/
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest
markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.highlight
extra_javascript:
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js
hooks:
  - docs/site_hooks.py
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
              warnings: false
            show_submodules: true
            show_source: false
            show_root_heading: false
            members_order: source
            heading_level: 2
            filters: ["!^_"]
validation:
  nav:
    omitted_files: info
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - The thesis arm in a dozen lines: tutorials/thesis_arm.md
      - Your own robot from a URDF: tutorials/own_robot.md
      - A Monte-Carlo sweep: tutorials/montecarlo.md
      - Your own controller: tutorials/own_controller.md
  - User guide:
      - Running the scenarios: running.md
      - Command reference: commands.md
      - Scenario file reference: scenario-schema.md
      - Python API by example: python-api.md
      - Robots from model files: robots.md
      - Results against the thesis: results.md
      - Benchmarks: benchmarks.md
      - Layout of the code: layout.md
  - How to add:
      - A robot: howto/add-robot.md
      - A controller: howto/add-controller.md
      - A scenario: howto/add-scenario.md
  - Background:
      - Physics and control: background.md
      - Equation index: equations.md
      - Thesis notes and errata: thesis-notes.md
  - Topics:
      - The general model: general-model.md
      - Residual momentum: momentum.md
      - Estimation: estimation.md
      - Nonlinear MPC: nmpc.md
      - Tube MPC: tube-mpc.md
      - Robust control: robust-control.md
      - Free-flying base: free-flying.md
      - Flexible joints and links: flexibility.md
      - Monte-Carlo sweeps: sweeps.md
      - What a sample changes in the Context: sweep-context.md
      - Reliability and limits: reliability.md
  - API reference:
      - ffsms_drake.model: api/model.md
      - ffsms_drake.control: api/control.md
      - ffsms_drake.mpc: api/mpc.md
      - ffsms_drake.planning: api/planning.md
      - ffsms_drake.estimation: api/estimation.md
      - ffsms_drake.analysis: api/analysis.md
      - ffsms_drake.common: api/common.md
      - ffsms_drake.systems: api/systems.md
      - ffsms_drake.diagrams: api/diagrams.md
      - ffsms_drake.scenarios: api/scenarios.md
      - ffsms_drake.cli: api/cli.md
