#!/usr/bin/env bash
# Prepares tools/gpu/check.sh for a GPU machine that has PyTorch but no Rust toolchain and no
# network: builds the bench executables (and `lfvoid` for its adapter self check) in release,
# strips and packs them into .gpu/, downloads the Vulkan loader packages into .gl/ and the
# diffusers wheel with the few packages it imports that such machines may lack into .whl/, checks
# that the tree that travels stays under 64 MiB, and prints the command to run there.
#
#   tools/gpu/prepare.sh            run in the repository root (or anywhere inside the checkout)
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"

# What travels: the repository's files plus these three ignored folders, at most 64 MiB in all.
LIMIT_BYTES=$((64 * 1024 * 1024))
# diffusers and what it imports beyond PyTorch and transformers' own dependencies: pure Python,
# except Pillow, built for the GPU machine's Python 3.12. check.sh installs those it lacks.
PURE_WHEELS=(diffusers==0.43.0 importlib_metadata==8.7.0 requests==2.34.2 urllib3==2.8.1 idna==3.22
  certifi==2026.10.19.post1 charset_normalizer==3.5.3)
PILLOW=pillow==13.0.0

for dir in .gpu .gl .whl; do
  if ! git check-ignore -q "$dir/"; then
    echo "error: $dir is not ignored by git; add /$dir/ to .gitignore" >&2
    exit 1
  fi
done

start=$(date +%s)

echo "== release build (bench executables and lfvoid)"
# "kind name executable" of every executable cargo built, wherever CARGO_TARGET_DIR puts them.
# Building benches builds the package's binaries too, with the same features: one build of the
# library serves all four (a separate `cargo build --release` would compile it again without the
# dev-dependencies' features).
executables=$(cargo bench --no-run --bench kernels --bench agent --bench unet --message-format=json |
  python3 -c '
import json, sys
for line in sys.stdin:
    message = json.loads(line)
    if message.get("reason") == "compiler-artifact" and message.get("executable"):
        print(message["target"]["kind"][0], message["target"]["name"], message["executable"])
')
staging=$(mktemp -d)
trap 'rm -rf "$staging"' EXIT
for target in "bin lfvoid" "bench kernels" "bench agent" "bench unet"; do
  path=$(awk -v target="$target" '$1 " " $2 == target { print $3 }' <<<"$executables")
  if [ -z "$path" ]; then
    echo "error: cargo built no executable for the $target" >&2
    exit 1
  fi
  strip -o "$staging/${target#* }" "$path"
done
mkdir -p .gpu
git rev-parse HEAD >"$staging/commit"
tar -C "$staging" -cf - . | xz -T1 -6 >.gpu/bin.tar.xz.tmp
mv .gpu/bin.tar.xz.tmp .gpu/bin.tar.xz
ls -l "$staging"

echo "== Vulkan loader packages (.gl)"
if ! ls .gl/libvulkan1_*.deb >/dev/null 2>&1; then
  mkdir -p .gl /tmp/amd64/partial
  apt_options=(-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/amd64)
  apt-get "${apt_options[@]}" update -qq
  (cd .gl && apt-get "${apt_options[@]}" download libvulkan1 libegl1 libglvnd0 libopengl0 libgl1 libglx0 libgles2)
fi
ls .gl

echo "== Python wheels (.whl)"
if ! ls .whl/diffusers-*.whl .whl/pillow-*.whl >/dev/null 2>&1; then
  mkdir -p .whl
  python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation py --platform any \
    -d .whl "${PURE_WHEELS[@]}"
  python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
    -d .whl "$PILLOW"
fi
ls .whl

echo "== size of what travels"
tracked=$( (git ls-files -z; git ls-files -z --others --exclude-standard) |
  xargs -0 -r stat -c %s 2>/dev/null | awk '{ s += $1 } END { print s + 0 }')
carried=$(find .gpu .gl .whl -type f -printf '%s\n' | awk '{ s += $1 } END { print s + 0 }')
total=$((tracked + carried))
printf 'repository files %d MiB, carried %d MiB, total %d MiB of %d\n' \
  $((tracked >> 20)) $((carried >> 20)) $((total >> 20)) $((LIMIT_BYTES >> 20))
if [ "$total" -gt "$LIMIT_BYTES" ]; then
  echo "error: the tree that travels is over 64 MiB; remove untracked files or large build outputs" >&2
  exit 1
fi

echo "prepared in $(($(date +%s) - start)) s. On the GPU machine, run (timeout 540 s):"
echo '  command: bash tools/gpu/check.sh'
echo '  carry:   [".gpu", ".gl", ".whl"]'
