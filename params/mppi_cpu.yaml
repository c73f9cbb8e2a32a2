# mppi_node on a 2-core CPU with a network model (issue 16): the largest K whose PIAug step
# fits 80 ms of the 100 ms tick. Use: --params-file params/mppi.yaml --params-file
# params/mppi_cpu.yaml -p model_path:=models/piaug.pt (or models/piaug_int8.pt).
# Measured (docs/results/mppi_bench.md, 2026-12-17, load about 1 on 2 cores, T = 50) with
#   OMP_NUM_THREADS=1 piaug bench mppi --K 2048 --nn-max-k 0 --repeats 21 --stages 0 --fit-ms 80
#   piaug bench mppi --K 2048 --nn-max-k 0 --repeats 21 --stages 0 --fit-ms 80   (2 threads)
# largest K (one / two threads): PIAug NN_OPT 192 / 384, the int8 file 192 / 384, the KBM
# 7808 / 10432 (the KBM needs no CPU profile: params/mppi.yaml's 2048 fits). 192 because the
# stack's processes run one torch thread each. In the whole stack on 2 cores (piaug replay
# at rate 1, docs/results/replay.md): 98 of 300 ticks on 2026-12-17; 299 of 300 on
# 2026-12-24, a day the same VM ran the PIAug step about 4x faster (then K = 384 still held
# 297 of 300, K = 576 only 169).
mppi_node:
  ros__parameters:
    mppi:
      num_samples: 192
