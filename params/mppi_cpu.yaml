# mppi_node on a 2-core CPU with a network model (issue 16): the largest K whose PIAug step
# fits 80 ms of the 100 ms tick. Use: --params-file params/mppi.yaml --params-file
# params/mppi_cpu.yaml -p model_path:=models/piaug.pt (or models/piaug_int8.pt).
# Measured (docs/results/mppi_bench.md, 2026-12-17, load about 1 on 2 cores, T = 50) with
#   OMP_NUM_THREADS=1 piaug bench mppi --K 2048 --nn-max-k 0 --repeats 9 --stages 0 --fit-ms 80
#   piaug bench mppi --K 2048 --nn-max-k 0 --repeats 9 --stages 0 --fit-ms 80   (2 threads)
# largest K: PIAug NN_OPT 192 on one thread and on two; the int8 file 192 / 320; the KBM
# 8064 / 8320 (the KBM needs no CPU profile: params/mppi.yaml's 2048 fits).
mppi_node:
  ros__parameters:
    mppi:
      num_samples: 192
