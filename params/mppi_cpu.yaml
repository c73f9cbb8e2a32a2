# mppi_node on a 2-core CPU with a network model (issue 16): the K whose PIAug step holds the
# 10 Hz tick in the whole stack. Use: --params-file params/mppi.yaml --params-file
# params/mppi_cpu.yaml -p model_path:=models/piaug.pt (or models/piaug_int8.pt).
# Measured 2026-12-24 after the per-step input gates of fast_rollout (docs/results/replay.md):
#   piaug replay <30 s simulator bag> --model models/piaug.pt --samples K --rate 1
# answered 297 / 292 / 299 and 298 / 296 / 179 of 300 ticks at K = 192 / 384 / 512 / 768 /
# 960 (median solve 35 / 51 / 58 and 55 / 77 / 107 ms). 512: the largest K with both runs
# >= 99 % and its p90 solve under 70 ms, a margin for a slower day (on 2026-12-17 this VM ran
# the PIAug step about 4x slower). The fit with mppi_node alone on the cores, `piaug bench mppi
# --fit-ms 80`, the same day: 960 (one thread) / 2048-2112 (two), which the whole stack does
# not hold (its other processes share the cores). The KBM needs no CPU profile:
# params/mppi.yaml's 2048 fits (bench fit 16640-22272).
mppi_node:
  ros__parameters:
    mppi:
      num_samples: 512
