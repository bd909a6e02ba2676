#!/bin/sh
# Builds the OpenMesh oracle of the foundation benchmark into target/bench/openmesh_foundation.
# Needs Debian's libopenmesh-dev (apt-get install -y libopenmesh-dev). Run from anywhere.
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
out="$root/target/bench"
mkdir -p "$out"
if [ ! -f /usr/include/OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh ]; then
    echo "OpenMesh headers not found: install libopenmesh-dev (apt-get install -y libopenmesh-dev)" >&2
    exit 1
fi
${CXX:-g++} -O2 -DNDEBUG -std=c++17 -o "$out/openmesh_foundation" "$root/bench/openmesh_foundation.cpp" -lOpenMeshCore
echo "built $out/openmesh_foundation"
