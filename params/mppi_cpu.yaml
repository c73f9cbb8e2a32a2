# mppi_node on a 2-core CPU with a network model (issue 16): the largest K whose PIAug step
# fits 80 ms of the 100 ms tick. Use: --params-file params/mppi.yaml --params-file
# params/mppi_cpu.yaml -p model_path:=models/piaug.pt (or models/piaug_int8.pt).
# Measured (docs/results/mppi_bench.md, 2026-12-17, load about 1 on 2 cores, T = 50) with
#   OMP_NUM_THREADS=1 piaug bench mppi --K 2048 --nn-max-k 0 --repeats 21 --stages 0 --fit-ms 80
#   piaug bench mppi --K 2048 --nn-max-k 0 --repeats 21 --stages 0 --fit-ms 80   (2 threads)
# largest K (one / two threads): PIAug NN_OPT 192 / 384, the int8 file 192 / 384, the KBM
# 7808 / 10432 (the KBM needs no CPU profile: params/mppi.yaml's 2048 fits). 192 because the
# stack's processes run one torch thread each. In the whole stack on 2 cores even this K
# does not hold the tick (piaug replay at rate 1: 98 of 300 ticks; docs/results/replay.md).
mppi_node:
  ros__parameters:
    mppi:
      num_samples: 192
