site_name: sumo_lc
site_description: Lane-change collision avoidance with cubic 3-D Bezier planning (Chen et al. 2019), MPC tracking and SUMO co-simulation
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      # Pages include the tables the benchmarks wrote: --8<-- "docs/results/<name>.md".
      base_path: ["."]
      check_paths: true
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Scenarios and every key: scenarios.md
  - Controllers and your own: controllers.md
  - KPIs and their definitions: kpis.md
  - How a run is measured: measurements.md
  - The closed loop: closed-loop.md
  - Robustness studies: robustness.md
  - Roads, lanes and the Frenet frame: roads.md
  - Sweeps, reports and Dask: sweeps.md
  - The method: METHOD.md
  - Performance: performance.md
  - Every refused input: bad-input.md
  - Development: development.md
# Included into pages, not pages of their own: the tables the benchmarks wrote
# (docs/results/) and the ones generated from the code (docs/generated/).
exclude_docs: |
  results/
  generated/
