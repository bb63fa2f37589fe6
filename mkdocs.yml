# The rehabctl documentation: `mkdocs build --strict` (tests/test_docs.py runs it). Everything is
# local: the material theme without Google Fonts, no CDN scripts.
site_name: rehabctl
site_description: Constrained physical human–robot interaction for rehabilitation robots
docs_dir: docs
strict: true
theme:
  name: material
  font: false
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            # an override without a docstring shows its base's (as Python's inspect.getdoc does),
            # so an override documents only what it changes
            extensions:
              - griffe_inherited_docstrings
            # the docstrings document paired arguments together ("q, dq: …") and state units
            # in words rather than annotations: no warnings for those (broken cross-references
            # still fail the strict build)
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
extra:
  generator: false  # no "Made with Material" link
markdown_extensions:
  - admonition
  - attr_list  # explicit heading anchors: ## Title { #id }
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
nav:
  - Home: index.md
  - Architecture: architecture.md
  - Math and the papers' corrections: math.md
  - Defaults and why: defaults.md
  - Operator and patient models: models.md
  - Reproductions: reproductions.md
  - Kernels and C export: kernels.md
  - Safety layer: safety.md
  - Safety defaults of the controllers: hardening.md
  - Comparison study: comparison.md
  # pages of the use layers
  - Devices: devices.md
  - Live app: live.md
  - Therapy sessions: sessions.md
  - User studies: study.md
  - Sweep engine (local, Ray): engine.md
  - API reference:
      - Constraints: api/constraints.md
      - Dynamics: api/dynamics.md
      - Control: api/control.md
      - Kernels: api/kernels.md
      - Robots: api/robots.md
      - Simulation: api/sim.md
      - Paths: api/paths.md
      - Placement: api/placement.md
      - Safety: api/safety.md
      - Experiments: api/experiments.md
      - Sweep engine: api/engine.md
      - Devices: api/devices.md
      - Live app: api/live.md
      - Sessions: api/sessions.md
      - User studies: api/study.md
