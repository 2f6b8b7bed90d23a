# Snakemake profile for a Slurm cluster (snakemake-executor-plugin-slurm: pip install -e .[cluster]).
#   snakemake --profile profiles/slurm all
# Every job of the DAG becomes one sbatch job; the resources live here, not in the rules.
# Site specific: set slurm_partition / slurm_account below (or pass --default-resources).
# Run for real on a one-node Slurm 22.05 (tests/cluster/slurm_local.sh; docs/cluster.md). On a site:
#  - the plugin runs every non-MPI job as `srun -n1 ...`; where the site's MpiDefault is pmi2 or pmix
#    that step carries Slurm's PMI and the stability rules' LAMMPS child processes (mpich wheel) abort
#    in MPI_Init ("PMI_Init returned -1"): every MD run is then recorded unstable. The job-step plugin
#    drops SLURM_*/SRUN_* variables, so `export SLURM_MPI_TYPE=none` does not reach that srun; it
#    needs MpiDefault=none or a LAMMPS launch without the PMI variables (the DEM scenes pass --mpi);
#  - without an accounting database (sacct fails) add `--slurm-status-command squeue` (the cluster's
#    MinJobAge must keep finished jobs visible for a few status polls);
#  - since Slurm 22.05 srun does not take --cpus-per-task from the job (srun(1)), and SRUN_CPUS_PER_TASK
#    is dropped by the job-step plugin: the workflow's launcher adds it to an srun `mpi` itself
#    (`srun --mpi=pmi2 -n <tasks> --cpus-per-task=<cpus_per_task>`, workflow/rules/common.smk), so
#    where tasks are bound to cores each rank gets its numba threads' cores; do not add it here.
executor: slurm
jobs: 200                  # jobs queued at once
latency-wait: 60           # shared file systems show outputs late
retries: 1                 # a node failure reruns the job once; DEM scenes resume from their checkpoints
rerun-incomplete: true
printshellcmds: true

config:
  - fit_chunks=20          # the fit's starts as 20 jobs (rule fit_starts), merged by the fit rule

default-resources:
  slurm_partition: "compute"
  # slurm_account: "my_project"
  mem_mb: 2000
  runtime: 20              # minutes

set-threads:
  fit_starts: 1
  fit: 2
  dem_scene: 8             # numba threads per MPI rank
  dem_compile: 8           # as dem_scene: it compiles the relax loop the scenes call (prange at > 1 thread)

set-resources:
  targets:                 # tabulated: seconds; PySCF (config/dft.yaml): about 45 min on 2 cores
    mem_mb: 16000
    runtime: 120
  fit_starts:              # 10 starts per block: about 5 s each
    mem_mb: 3000
    runtime: 20
  fit:                     # merge + the Fig. 2 optimizer comparison
    mem_mb: 4000
    runtime: 30
  stability_md:            # 512-atom LAMMPS NVE, 10 ps: about 10 min on one core
    mem_mb: 1000
    runtime: 30
  stability_phonons:
    mem_mb: 2000
    runtime: 20
  transferability:
    mem_mb: 2000
    runtime: 20
  dem_scene:               # elements over 4 MPI ranks (srun -n 4 msdem dem-scene ...), 8 threads each
    mpi: "srun --mpi=pmi2"    # MPICH (the mpich wheel) speaks PMI-2; a site MPI may need another --mpi
    tasks: 4
    cpus_per_task: 8
    mem_mb: 32000
    runtime: 240
  report:
    mem_mb: 4000
    runtime: 20
