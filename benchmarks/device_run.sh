#!/usr/bin/env bash
# On the device machine (an H100/H200 lent by the `device` tool; ../shared/device/README.md says how
# Warp and PyOpenCL travel in .device/a and .device/b): unpack them, check the kernels against the
# float64 reference on the GPU, run the benchmarks (kernels_speed, mc_speed). Logs and JSON under $OUT.
# Before: here, `bash ../shared/device/warp-carry.sh`, the cp312 pyopencl, pytools, platformdirs and
# siphash24 wheels into .device/b, and `python benchmarks/aot_build.py` (.device/warpcache, sm_90).
# Calls: 1) carry [.device/a, .device/warpcache], command `true`; 2) right after, carry [.device/b],
# command `bash benchmarks/device_run.sh`. (A cold CUDA build of the evaluation kernel costs minutes
# of ptxas: the first try of 2026-12-13 ran out its 600 s before a figure came back.)
#   bash benchmarks/device_run.sh            (GRID=201x201x13 PSI=721 by default)
#   PARTS=none THEN="python3 benchmarks/full_split.py" bash benchmarks/device_run.sh   (one experiment)
#   PARTS=none THEN="python3 benchmarks/full_split.py --quick" bash benchmarks/device_run.sh
#     (the full evaluation by stage, the refinement by metric, the pipeline's block sizes and streams)
#   PARTS=none THEN="python3 benchmarks/device_ab.py OTHER_CHECKOUT" bash benchmarks/device_run.sh
#     (a lean run for a short lease: tip-corner kernel and ceiling, the full grid of two checkouts)
set -u
[ -d /tmp/wp/warp ] || { mkdir -p /tmp/wp && cat .device/a/warp.tar.xz.00 .device/b/warp.tar.xz.01 | xz -d | tar x -C /tmp/wp; }
[ -d /tmp/wp/pyopencl ] || python3 -m pip install -q --no-deps --target /tmp/wp .device/b/*.whl 2>/dev/null
# kernels compiled here ahead of time (python benchmarks/aot_build.py) travel in .device/warpcache
[ -d /tmp/warpcache ] || { mkdir -p /tmp/warpcache && cp -r .device/warpcache/. /tmp/warpcache/ 2>/dev/null; }
export PYTHONPATH=/tmp/wp:$PWD WARP_CACHE_PATH=/tmp/warpcache SWG_CACHE_DIR=/tmp/swgcache PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
# NVIDIA's OpenCL driver, if the image has its library but no ICD file for it
if ! grep -qs nvidia /etc/OpenCL/vendors/*.icd; then
  lib=$(ldconfig -p 2>/dev/null | awk '/libnvidia-opencl.so.1/ {print $NF; exit}')
  if [ -n "$lib" ]; then mkdir -p /tmp/icd && cp /etc/OpenCL/vendors/*.icd /tmp/icd/ 2>/dev/null
    echo "$lib" > /tmp/icd/nvidia.icd && export OCL_ICD_VENDORS=/tmp/icd; fi
fi
{ nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv; python3 --version;
  python3 -c "import numpy, warp; print('numpy', numpy.__version__, 'warp', warp.config.version)";
  python3 -c "import pyopencl as cl; print([(p.name, [d.name for d in p.get_devices()]) for p in cl.get_platforms()])"; } 2>&1 | tee "$OUT/env.txt"
# Warp first (its cubins travel ready), then OpenCL on NVIDIA's driver (compiled there); each step is
# bounded so that a slow build cannot take the figures already made with it. PARTS="warp" or
# PARTS="opencl" runs one half (one call each keeps a call inside its 600 s).
for part in ${PARTS:-warp opencl}; do
  [ "$part" = none ] && continue
  be=$part; [ "$part" = warp ] && be=warp:cuda:0
  prec=${PRECISIONS:-float32,float64}; [ "$part" = opencl ] && prec=${CL_PRECISIONS:-float32,float64}
  timeout ${T_CHECK:-120} python3 benchmarks/check_device.py --backend $be --designs ${CHECK:-200} --precisions $prec 2>&1 | tee "$OUT/check_$part.txt"
  timeout ${T_BENCH:-200} python3 benchmarks/kernels_speed.py --grid ${GRID:-201x201x13} --psi ${PSI:-721} --backends $be --precisions $prec \
    --repeat ${REPEAT:-2} --numpy-designs 96 --json-out "$OUT/bench_$part.json" 2>&1 | tee "$OUT/bench_$part.txt"
  timeout ${T_MC:-150} python3 benchmarks/mc_speed.py --backends $be --precisions $prec --samples ${MC_SAMPLES:-2048} --batch ${MC_BATCH:-0} \
    --numpy-samples 1 2>&1 | tee "$OUT/mc_$part.txt"
done
# THEN="python3 benchmarks/full_split.py ..." runs one more command in the same environment
if [ -n "${THEN:-}" ]; then eval "$THEN" 2>&1 | tee "$OUT/then.txt"; fi
