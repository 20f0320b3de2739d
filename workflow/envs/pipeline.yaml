# Conda environment for `--sdm conda`: the same packages as pyproject.toml (pins in constraints.txt).
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python=3.11
  - pip
  - pip:
      - -c ../../constraints.txt
      - -e ../..
