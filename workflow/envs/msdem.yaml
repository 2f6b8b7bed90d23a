# The software of every rule (snakemake --sdm conda): Python 3.11 and the msdem package of this
# repository with its dependencies (pyproject.toml; LAMMPS and MPICH come as wheels).
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -e ../..
