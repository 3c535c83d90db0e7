site_name: shapeopt
site_description: Discrete shape optimization in Python, with a Flory–Rehner hydrogel plugin
repo_name: shapeopt
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Coming from Morpho: coming-from-morpho.md
  - Gallery: gallery.md
  - Guide:
      - Architecture: architecture.md
      - Meshes: meshes.md
      - Integrals and fields: integrals.md
      - Elasticity and curvature: elasticity-and-curvature.md
      - Optimization: optimization.md
      - Hydrogels: hydrogel.md
      - Movable beads: movable-beads.md
      - Swelling kinetics: kinetics.md
      - The study and the hydrogel command: study.md
      - Sweeps, records and checkpoints: sweeps.md
      - Analysis: analysis.md
      - The paper's protocol: paper-protocol.md
      - Speed and accuracy: speed-accuracy.md
      - Writing a plugin: plugins.md
  - API reference:
      - Mesh: reference/mesh.md
      - Selections and fields: reference/fields-selections.md
      - Functionals: reference/functionals.md
      - Constraints: reference/constraints.md
      - Geometry and obstacles: reference/geometry.md
      - Problem: reference/problem.md
      - Optimizers and results: reference/optimizers.md
      - Hydrogel functionals: reference/hydrogel.md
      - Study: reference/study.md

# broken links, missing pages and unknown anchors are warnings, which --strict turns into errors
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

# docs/hooks.py: Sphinx roles in docstrings rendered as code (on_page_content)
hooks:
  - docs/hooks.py

# the gallery's generator and the hooks are scripts, not pages
exclude_docs: |
  gallery.py
  hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_symbol_type_heading: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: false
            heading_level: 2
