#!/usr/bin/env bash
# Regenerates the README pictures in docs/img/ with the project's own
# commands (mpcgen plot, formation simulate). Deterministic: the same laws
# and seeds give the same bytes.
#
#   scripts/pictures.sh            # all pictures
#
# The partition pictures use the committed laws in generated/src when they
# exist (the shipped controllers), else solve the spec into a temp dir.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --release --quiet -p mpcgen -p formation
mpcgen=target/release/mpcgen
formation=target/release/formation
out=docs/img
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# The law file of a spec: committed, or freshly solved.
law_of() {
    local name=$1
    if [ -f "generated/src/$name.law.json" ]; then
        echo "generated/src/$name.law.json"
    else
        "$mpcgen" build "specs/$name.json" --out-dir "$tmp" --quiet >/dev/null
        echo "$tmp/$name.law.json"
    fi
}

# The paper's controller: partition of the tracking-error space on the
# slice θ_e = 0 (dims x_e, y_e), whole box and the band around the origin.
uni=$(law_of unicycle_paper)
names='x_e [m],y_e [m],θ_e [rad]'
"$mpcgen" plot "$uni" --dims 0,1 --at 2=0 --labels "$names" \
    -o "$out/unicycle_paper_partition.svg"
"$mpcgen" plot "$uni" --dims 0,1 --at 2=0 --labels "$names" \
    --window=-0.3,0.3,-0.1,0.1 -o "$out/unicycle_paper_partition_zoom.svg"
echo "wrote $out/unicycle_paper_partition.svg $out/unicycle_paper_partition_zoom.svg"

# The double integrator: partition and the input over it.
di=$(law_of double_integrator)
"$mpcgen" plot "$di" --dims 0,1 --labels 'position,velocity' \
    -o "$out/double_integrator_partition.svg"
"$mpcgen" plot "$di" --dims 0,1 --labels 'position,velocity' --value u0 \
    --resolution 120 -o "$out/double_integrator_u0.svg"
echo "wrote $out/double_integrator_partition.svg $out/double_integrator_u0.svg"

# A platoon run: four robots on the figure-eight scenario under explicit
# MPC, the paths and the pursuers' longitudinal errors.
"$formation" simulate --controller empc --scenario figure_eight --robots 4 --seed 1 \
    --out "$tmp/run" >"$tmp/run.txt"
cp "$tmp/run/trajectories.svg" "$out/platoon_figure_eight_trajectories.svg"
cp "$tmp/run/longitudinal_error.svg" "$out/platoon_figure_eight_longitudinal_error.svg"
echo "wrote $out/platoon_figure_eight_trajectories.svg $out/platoon_figure_eight_longitudinal_error.svg"
