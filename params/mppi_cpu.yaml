# mppi_node on a 2-core CPU with a network model (issue 16): the largest K whose PIAug step
# fits 80 ms of the 100 ms tick. Use: --params-file params/mppi.yaml --params-file
# params/mppi_cpu.yaml -p model_path:=models/piaug.pt (or models/piaug_int8.pt).
# Find K with: OMP_NUM_THREADS=1 piaug bench mppi --K 2048 --nn-max-k 0 --fit-ms 80
# (the "largest K" line for PIAug NN_OPT). NOT MEASURED FOR THIS VALUE: the only fit run
# (docs/results/mppi_bench.md, load average 42 on 2 cores) found no K >= 64 that fits, so
# 384 is an estimate from the low-load run kept in docs/results/mppi_bench.md (PIAug NN_OPT
# 0.186 s at K = 1024, load 0.6-0.9, scaled linearly to 80 ms, rounded down to a multiple
# of 64). Replace it with a measured largest_K.
mppi_node:
  ros__parameters:
    mppi:
      num_samples: 384
