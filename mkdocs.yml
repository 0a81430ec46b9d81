# The documentation site: pip install ".[docs]" && mkdocs build --strict (or mkdocs serve).
site_name: tethercontrol
site_description: Control design for N-body tethered satellite systems
docs_dir: docs
site_dir: site
strict: true
# The hooks are build code, not pages.
exclude_docs: |
  /hooks/

theme:
  name: material
  font: false  # the system fonts: the site loads nothing from outside the repository
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      toggle:
        icon: material/weather-night
        name: dark mode
    - scheme: slate
      toggle:
        icon: material/weather-sunny
        name: light mode

extra:
  generator: false

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

hooks:
  - docs/hooks/cli_reference.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            extensions:
              - docs/hooks/griffe_controllers.py
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_symbol_type_heading: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            members_order: source
            merge_init_into_class: true
            filters: ["!^_"]
            heading_level: 2

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: !relative $config_dir
      check_paths: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - LQR on TECS: tutorials/lqr.md
      - Optimal deployment: tutorials/optimal-deployment.md
      - MPC with a tension window: tutorials/mpc.md
      - The paper's tables: tutorials/paper-tables.md
      - Parameters and sensitivities: tutorials/sensitivities.md
  - Model derivation: model.md
  - Architecture: architecture.md
  - Decisions: decisions.md
  - Truth model (beads): truth-model.md
  - Sensors and LQG: sensors.md
  - Conventions: conventions.md
  - Validation: validation.md
  - Sweeps: sweeps.md
  - Command line: cli.md
  - API reference:
      - tethercontrol: api/index.md
      - Systems and files: api/system.md
      - Model and parameters: api/model.md
      - Equilibrium: api/equilibrium.md
      - Linear model and modes: api/linear.md
      - Sensitivities: api/sensitivity.md
      - Simulation: api/simulate.md
      - Length profiles: api/profiles.md
      - Controllers: api/controllers.md
      - Workflows and cases: api/workflows.md
      - Sensors, observability and actuators: api/sensors.md
      - Crawlers: api/crawlers.md
      - Elliptic orbits and Floquet: api/floquet.md
      - Sweeps: api/sweeps.md
      - Truth model (beads): api/truth.md
