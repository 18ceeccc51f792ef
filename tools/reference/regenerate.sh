#!/usr/bin/env bash
# Regenerates every Stable Diffusion reference fixture under tests/fixtures.
# Usage: tools/reference/regenerate.sh [PYTHON]   (PYTHON: an interpreter with requirements.txt installed; default python3)
set -euo pipefail

python=${1:-python3}
reference=$(cd "$(dirname "$0")" && pwd)
fixtures=$(cd "$reference/../.." && pwd)/tests/fixtures
run() { "$python" "$reference/$1" "${@:2}"; }

run make_tokenizer.py "$fixtures/tokenizer"
run make_prompts.py "$fixtures/tokenizer" "$fixtures/tokenizer/prompts.json"
for name in tiny-a tiny-b; do
    run make_tiny_sd.py "$name" "$fixtures/sd/$name" --tokenizer "$fixtures/tokenizer"
    run make_golden.py "$name" "$fixtures/sd/$name"
done
run make_single_file.py "$fixtures/sd/tiny-a" "$fixtures/sd/tiny-a-single.safetensors" "$fixtures/sd/tiny-a-single-keys.json"
for name in tiny-a tiny-b; do
    run make_inversion_golden.py "$fixtures/sd/$name" "$fixtures/inversion/$name"
    run make_edit_golden.py "$fixtures/sd/$name" "$fixtures/inversion/$name" "$fixtures/inversion/$name"
done
run make_control_golden.py "$fixtures/tokenizer" "$fixtures/control"
run make_dreambooth_golden.py "$fixtures/sd/tiny-a" "$fixtures/dreambooth"
run make_agent_golden.py "$fixtures/agent"
run make_ip2p_golden.py "$fixtures/sd/tiny-a" "$fixtures/ip2p"
for name in clip-a clip-b; do
    run make_tiny_clip.py "$name" "$fixtures/clip/$name"
done

echo "tests/fixtures: $(du -sh "$fixtures" | cut -f1) in total"
