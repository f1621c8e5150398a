#!/usr/bin/env bash
# Seeds fuzz/corpus/<target>/ with real files: the BVH fixtures and shared BVH files cut to a few
# dozen frames, the first lines of Human3.6M and CMU exp-map clips, and tiny run folders trained
# by the daelstm binary (run.json, and run.json + NUL + weights). Needs `cargo build` and
# scripts/fetch-data.sh first; Human3.6M text never leaves the ignored corpus folder.
set -euo pipefail
cd "$(dirname "$0")"
root=..
data=${DAELSTM_DATA:-$root/data}
bin=${DAELSTM_BIN:-$root/target/debug/daelstm}
c=corpus
mkdir -p $c/bvh $c/expmap_text $c/run_json $c/model_file
# BVH: the header and the first 30 frames (libFuzzer mutates small inputs far faster).
cut_bvh() { awk -v n="$2" '/^[Ff]rame [Tt]ime/ {print; f=1; next} f && n-- <= 0 {exit} {print}' "$1"; }
for f in $root/tests/fixtures/*/*.bvh $(ls $data/bvh11-cmu131/*.bvh 2>/dev/null | head -3) \
         $(ls $data/dataset-1/data/*.bvh 2>/dev/null | head -3); do
    cut_bvh "$f" 30 > "$c/bvh/$(basename "$f")"
done
cp $root/tests/fixtures/bandai/*.bvh $c/bvh/full-bandai.bvh
# Exp-map text: a first byte (even: Human3.6M, odd: CMU), then 20 lines.
for f in $(ls $data/h3.6m/dataset/S1/*.txt 2>/dev/null | head -4); do
    { printf '\000'; head -20 "$f"; } > "$c/expmap_text/h36m-$(basename "$f")"
done
for f in $(ls $data/cmu_mocap/train/*/*.txt 2>/dev/null | head -4); do
    { printf '\001'; head -20 "$f"; } > "$c/expmap_text/cmu-$(basename "$f")"
done
# Run folders of each predicting model, trained for one epoch on two copies of the Bandai clip.
tmp=$(mktemp -d)
mkdir -p $tmp/bandai
cp $root/tests/fixtures/bandai/dataset-1_walk_normal_002.bvh $tmp/bandai/a.bvh
cp $tmp/bandai/a.bvh $tmp/bandai/b.bvh
for model in lstm3lr erd dae-lstm dae; do
    "$bin" train --model $model --data bvh:$tmp/bandai --out $tmp/$model --epochs 1 \
        --finetune-epochs 1 --batches-per-epoch 1 --hidden 4 --dae-hidden 4 --window 5 >/dev/null
    cp $tmp/$model/run.json $c/run_json/$model.json
    { cat $tmp/$model/run.json; printf '\000'; cat $tmp/$model/model-1.bpk; } > $c/model_file/$model
done
rm -rf "$tmp"
ls $c/* | head -50
