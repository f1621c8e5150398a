#!/usr/bin/env bash
# Unpacks the shared motion-capture archives into the project's ignored data folder.
#   DAELSTM_SHARED  where the archives are   (default: ../shared/data beside the repository)
#   DAELSTM_DATA    where they are unpacked  (default: data/ in the repository)
# Archives already unpacked are skipped. Exits 1 if the archives are not there.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
shared=${DAELSTM_SHARED:-$root/../shared/data}
dest=${DAELSTM_DATA:-$root/data}
if [ ! -d "$shared" ]; then
  echo "fetch-data: no archives at $shared (set DAELSTM_SHARED)" >&2
  exit 1
fi
mkdir -p "$dest"
# archive -> a path it creates, to tell whether it is unpacked already
for pair in "h36m-expmap.tar.gz:h3.6m/dataset" "cmu-expmap.tar.gz:cmu_mocap" \
            "cmu131-bvh.tar.gz:bvh11-cmu131" "bandai-namco-dataset1.tar.gz:dataset-1/data" \
            "locomotion-bvh.tar.gz:locomotion/cmu"; do
  archive=${pair%%:*}; marker=${pair#*:}
  if [ -e "$dest/$marker" ]; then continue; fi
  if [ ! -f "$shared/$archive" ]; then echo "fetch-data: $shared/$archive missing, skipped" >&2; continue; fi
  echo "fetch-data: unpacking $archive into $dest"
  tar xzf "$shared/$archive" -C "$dest"
done
