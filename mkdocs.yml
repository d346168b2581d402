site_name: navpdr
site_description: Pedestrian dead reckoning from a phone's sensors, map-matched onto OpenStreetMap walkways
docs_dir: docs
strict: true
theme:
  name: material
  font: false  # no Google Fonts: the site reads offline
  features:
    - navigation.sections
    - content.code.copy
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
            show_source: false
            docstring_style: sphinx
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The walk format: walk-format.md
  - Readers and formats: readers.md
  - PDR methods: pdr.md
  - Maps: maps.md
  - The matcher: matcher.md
  - The matching core: matcher-core.md
  - Walks nobody tuned on: robustness.md
  - Bad input: input-validation.md
  - The simulator: simulator.md
  - The stress set: stress-set.md
  - The server: server.md
  - Batch matching: batch.md
  - Benchmarks: benchmarks.md
  - API reference: api.md
