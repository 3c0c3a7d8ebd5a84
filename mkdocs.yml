# The API reference (`make docs`; tests/test_docs.py builds it in strict mode): one page per
# subpackage, generated from the numpydoc docstrings by mkdocstrings, which reads the source
# with griffe and imports nothing.
site_name: teachermodel API reference
docs_dir: docs/reference
site_dir: build/docs
use_directory_urls: false
strict: true
theme:
  name: mkdocs
  highlightjs: false
nav:
  - Home: index.md
  - study: study.md
  - feedback: feedback.md
  - model: model.md
  - analysis: analysis.md
  - training: training.md
  - plots: plots.md
  - envs: envs.md
  - app: app.md
  - cli: cli.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
markdown_extensions:
  - toc:
      permalink: true
plugins:
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          load_external_modules: false
          options:
            extensions:
              - docs/griffe_lazy.py:LazyFaces
            docstring_style: numpy
            filters: public
            show_submodules: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 1
            members_order: [__all__, source]
            group_by_category: false
            summary: true
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            show_if_no_docstring: true
