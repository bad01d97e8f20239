# The documentation site: `make docs` builds it into site/ (mkdocs build --strict).
# Everything it needs is in the docs extra of pyproject.toml; the build and the site fetch
# nothing from another host (no web fonts, no CDN, no plugin that needs the network).
site_name: ACT-FLEX
site_description: Explainable, robot-agnostic disassembly from exploded-view CAD drawings
docs_dir: docs
strict: true

theme:
  name: material
  font: false
  palette:
    primary: indigo
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

plugins:
  - search

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences

validation:
  omitted_files: warn
  absolute_links: warn
  anchors: warn

# Benchmark outputs (CSV, PNG, summaries) and the example robot templates are linked from the
# pages but are not pages of their own.
not_in_nav: |
  /results/
  /examples/

nav:
  - Overview: index.md
  - Monitor: monitor.md
  - API: api.md
  - Settings: settings.md
  - Access, roles and limits: access.md
  - Model servers: models.md
  - Products and drawings: products.md
  - Robots:
      - Robots: robots.md
      - Robot description packages: ROBOT_PACKAGES.md
  - Human in the loop: human-in-the-loop.md
  - Memory and rehearsal: memory-and-rehearsal.md
  - Benchmarks: benchmarks.md
  - Deployment: deployment.md
  - Architecture: ARCHITECTURE.md
  - Results: RESULTS.md
  - Development: development.md
