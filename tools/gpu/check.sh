#!/usr/bin/env bash
# lfvoid against PyTorch on one GPU, in one go: the kernel bench (GFLOP/s and the share of the
# float32 peak PyTorch reaches), an SD-1.5-shaped U-Net CFG call (f32 and f16, in lfvoid and in
# diffusers), a DrQ-v2 update at batch 256 and a classifier round, each next to PyTorch's run on
# the same device in the same run. It writes the raw logs and figures.json (every figure) to $OUT
# when set (else a temporary folder) and prints a markdown table last. Meant to take under 8
# minutes on one H100; not timed on one yet.
#
# It needs what tools/gpu/prepare.sh put in .gpu/ (the bench executables and lfvoid), .gl/ (the
# Vulkan loader, unpacked here when the system has none) and .whl/ (diffusers, installed to
# /tmp/site). PyTorch, transformers and safetensors come from the machine: where PyTorch is
# missing, only lfvoid's half runs (without the SD-1.5 call, whose random folder PyTorch writes)
# and the table says so.
#
#   bash tools/gpu/check.sh           on the GPU machine, as root, in the repository root
#   bash tools/gpu/check.sh --quick   a dry run on the software adapter, a few minutes on two
#                                     cores: the smallest kernel cases, the U-Net bench on tiny-a
#                                     only, the agent's update only, PyTorch on the CPU
#
# PYTHON picks the interpreter (default python3); LFVOID_ADAPTER the adapter (default: nvidia).
set -euo pipefail
cd "$(dirname "$0")/../.."

quick=0
case "${1:-}" in
  --quick) quick=1 ;;
  "") ;;
  *) echo "usage: $0 [--quick]" >&2; exit 2 ;;
esac
PYTHON=${PYTHON:-python3}
export PYTHONUNBUFFERED=1 PYTHONDONTWRITEBYTECODE=1
out=${OUT:-$(mktemp -d /tmp/lfvoid-gpu-check.XXXXXX)}
mkdir -p "$out"
work=$(mktemp -d /tmp/lfvoid-gpu-work.XXXXXX)
trap 'rm -rf "$work"' EXIT
failed=()
notes=()

# Runs one named step, its output also appended to $out/LOG; a failed step is reported at the end
# and the rest still run, so the table shows whatever was measured.
step() {
  local name=$1 log=$2
  shift 2
  local start=$SECONDS
  echo "== $name" | tee -a "$out/$log"
  if "$@" 2>&1 | tee -a "$out/$log"; then
    echo "   $name: $((SECONDS - start)) s"
  else
    echo "FAILED: $name (see $out/$log)"
    failed+=("$name")
  fi
}

if [ ! -f .gpu/bin.tar.xz ]; then
  echo "error: .gpu/bin.tar.xz is missing: run tools/gpu/prepare.sh on the build machine and carry .gpu" >&2
  exit 1
fi

# PyTorch's half needs torch (with CUDA on the GPU machine); without it lfvoid's half still runs.
probe='import torch'
if [ "$quick" = 0 ]; then probe="$probe; assert torch.cuda.is_available(), 'torch ' + torch.__version__ + ' sees no CUDA device'"; fi
if why=$("$PYTHON" -c "$probe" 2>&1); then
  torch=1
else
  torch=0
  why=$(tail -n 1 <<<"$why")
  echo "PyTorch is not usable in $PYTHON ($why): only lfvoid's half is measured"
  notes+=("PyTorch is not usable in $PYTHON ($why): its column is empty, no peak is measured, and lfvoid's SD-1.5 call is not timed (PyTorch writes its folder).")
fi

if [ "$quick" = 0 ]; then
  # The Vulkan loader, where the system has none (the driver's own files are mounted).
  if ! ldconfig -p | grep 'libvulkan\.so\.1' >/dev/null; then
    if ! ls .gl/libvulkan1_*.deb >/dev/null 2>&1; then
      echo "error: no Vulkan loader here and none in .gl: carry .gl from tools/gpu/prepare.sh" >&2
      exit 1
    fi
    for f in .gl/*.deb; do dpkg -x "$f" /; done
    ldconfig
  fi
  nvidia=/usr/local/nvidia/share
  if [ -z "${VK_DRIVER_FILES:-}" ] && [ -e "$nvidia/vulkan/icd.d/nvidia_icd.json" ] &&
    ! ls /usr/share/vulkan/icd.d/nvidia_icd*.json /etc/vulkan/icd.d/nvidia_icd*.json >/dev/null 2>&1; then
    export VK_DRIVER_FILES=$nvidia/vulkan/icd.d/nvidia_icd.json
    export __EGL_VENDOR_LIBRARY_FILENAMES=$nvidia/glvnd/egl_vendor.d/10_nvidia.json
  fi
  if [ "$torch" = 1 ]; then
    # diffusers, and of what it imports (module:wheel) the packages this machine lacks.
    wheels=(.whl/diffusers-*.whl)
    for pair in importlib_metadata:importlib_metadata requests:requests urllib3:urllib3 idna:idna certifi:certifi \
      charset_normalizer:charset_normalizer PIL:pillow; do
      "$PYTHON" -c "import ${pair%%:*}" 2>/dev/null || wheels+=(.whl/"${pair#*:}"-*.whl)
    done
    echo "installing to /tmp/site: ${wheels[*]#.whl/}"
    if ! "$PYTHON" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site "${wheels[@]}"; then
      echo "warning: the wheels in .whl did not install: diffusers' U-Net call may fail"
    fi
    export PYTHONPATH=/tmp/site${PYTHONPATH:+:$PYTHONPATH}
  fi
  export LFVOID_ADAPTER=${LFVOID_ADAPTER:-nvidia}
  device=cuda
  # Criterion's settings for the groups that do not fix their own (the U-Net's).
  criterion=(--warm-up-time 1 --measurement-time 2)
else
  export LFVOID_ADAPTER=software
  export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$(mktemp -d)}
  chmod 700 "$XDG_RUNTIME_DIR"
  device=cpu
  criterion=(--quick)
fi

bin=$work/bin
mkdir -p "$bin"
"$PYTHON" -c '
import sys, tarfile
with tarfile.open(sys.argv[1]) as archive:
    # The "data" filter (refusing links out of the folder) exists from Python 3.11.4 and 3.12 on.
    archive.extractall(sys.argv[2], **({"filter": "data"} if hasattr(tarfile, "data_filter") else {}))
' .gpu/bin.tar.xz "$bin"
if git rev-parse HEAD >/dev/null 2>&1 && [ "$(git rev-parse HEAD)" != "$(cat "$bin/commit")" ]; then
  echo "warning: the executables were built from $(cat "$bin/commit"), the tree is at $(git rev-parse HEAD)"
fi
export CRITERION_HOME=$work/criterion CARGO_TARGET_DIR=$work

# The adapter, fail loudly when it is the CPU's.
if [ "$quick" = 0 ] && command -v nvidia-smi >/dev/null; then nvidia-smi -L | tee -a "$out/info.log"; fi
if ! "$bin/lfvoid" info 2>&1 | tee -a "$out/info.log"; then
  echo "error: lfvoid found no working adapter for LFVOID_ADAPTER=$LFVOID_ADAPTER (see $out/info.log)" >&2
  exit 1
fi
adapter=$(sed -n 's/^adapter  *//p' "$out/info.log" | head -1)
if [ "$quick" = 0 ] && grep -q '^device type  Cpu' "$out/info.log"; then
  echo "error: wgpu chose the CPU adapter '$adapter', not the GPU: is the Vulkan driver visible?" >&2
  exit 1
fi
echo "adapter: $adapter"

if [ "$quick" = 0 ]; then
  # Only lfvoid's side of the kernel bench: PyTorch on the same device is the baseline here.
  kernel_filter=/lfvoid/
  torch_kernels=(--device "$device")
else
  kernel_filter='/lfvoid/(1024x640x640|drq 32->32 41x41 b256|cross 8h 4096x77 d40)$'
  torch_kernels=(--device "$device" --peak-size 2048 --budget 0.2)
fi
if [ "$torch" = 1 ]; then
  step "PyTorch kernels" torch.log "$PYTHON" tools/gpu/bench_kernels_torch.py "${torch_kernels[@]}" \
    --json "$work/torch_kernels.json"
fi
step "lfvoid kernels" kernels.log "$bin/kernels" --bench "$kernel_filter" "${criterion[@]}"
# Where the adapter has cooperative matrices: their self check, then the f16 matmul on them (the
# kernel bench's summary prints it as "ratio coopmat").
if grep -q 'cooperative-matrix: yes' "$out/info.log"; then
  step "lfvoid cooperative-matrix self check" coopmat.log env LFVOID_KERNELS=coopmat "$bin/lfvoid" info
  step "lfvoid cooperative-matrix f16 matmul" coopmat.log env LFVOID_KERNELS=coopmat "$bin/kernels" \
    --bench '^matmul/lfvoid-coopmat-f16/' "${criterion[@]}"
else
  notes+=("no cooperative-matrix run: $(grep -o 'cooperative-matrix: no.*' "$out/info.log" | head -1)")
fi

if [ "$quick" = 0 ] && [ "$torch" = 1 ]; then
  step "SD-1.5-shaped folder, diffusers' U-Net call" torch.log "$PYTHON" tools/reference/make_sd15_shaped.py "$work/sd15" \
    --tokenizer tests/fixtures/tokenizer --threads "$(nproc)" --time 256 --device "$device" --dtype f32 f16 \
    --repeats 10 --json "$work/torch_unet.json"
fi
if [ -d "$work/sd15" ]; then
  step "lfvoid U-Net" unet.log env LFVOID_SD15="$work/sd15" "$bin/unet" --bench "${criterion[@]}"
else
  # tiny-a only: the executable, its fixture and the adapter are checked; the table gets no row.
  step "lfvoid U-Net (tiny-a only, no SD-1.5 folder)" unet.log "$bin/unet" --bench "${criterion[@]}"
fi

if [ "$quick" = 0 ]; then
  torch_agent=(--repeats 20)
  agent_filter='^agent/'
else
  # The classifier round is minutes on two cores and on the software adapter.
  torch_agent=(--repeats 1 --only update)
  agent_filter='^agent/update'
  notes+=("quick: the classifier round is left out on both sides.")
fi
if [ "$torch" = 1 ]; then
  step "PyTorch agent" torch.log "$PYTHON" tools/reference/bench_agent_torch.py --device "$device" "${torch_agent[@]}" \
    --json "$work/torch_agent.json"
fi
# The loop's frames/s needs no comparison here: only the update and the classifier round.
step "lfvoid agent" agent.log "$bin/agent" --bench "$agent_filter" "${criterion[@]}"

echo "done in $SECONDS s; logs and figures.json in $out"
if [ "${#failed[@]}" -gt 0 ]; then echo "failed steps: ${failed[*]}"; fi
note_args=()
for note in "${notes[@]}"; do note_args+=(--note "$note"); done
"$PYTHON" tools/gpu/summarize.py --criterion "$CRITERION_HOME" --adapter "$adapter" \
  --torch-kernels "$work/torch_kernels.json" --torch-unet "$work/torch_unet.json" \
  --torch-agent "$work/torch_agent.json" --json "$out/figures.json" "${note_args[@]}" | tee "$out/table.md"
[ "${#failed[@]}" -eq 0 ]
