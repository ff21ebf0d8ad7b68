# The documentation site: `make docs` builds it into site/ (offline: no plugin fetches anything
# at build time, and the theme's web fonts are off so the pages read offline too).
# tests/ops/test_docs.py builds it with --strict.
site_name: pgt-study
site_description: Parameter-state studies of planetary gear train dynamics
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  font: false  # the default fetches Roboto from a font CDN in the reader's browser
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search  # client-side index, built with the site
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            # the docstrings are prose, not Google/NumPy sections: render them as Markdown
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            show_if_no_docstring: true  # status, cancel, delete: the signature says it all
            filters: ["!^_"]
            merge_init_into_class: true
nav:
  - Home: index.md
  - User guide: guide.md
  - The model: model.md
  - Campaigns and the store: campaign.md
  - Reproducing the paper: reproduction.md
  - Performance: performance.md
  - The lockstep kernel: kernel.md
  - API reference:
      - Client: reference/client.md
      - Study spec: reference/spec.md
      - Store queries: reference/queries.md
      - pgtcore: reference/pgtcore.md
