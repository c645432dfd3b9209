#!/usr/bin/env bash
# Make the figures committed in docs/ (the only thing that writes there), each with the
# README's own command, its output sent to a temporary directory, then copied in.
#
# Usage: scripts/make_figures.sh [--list] [--out DIR] [GROUP ...]
#   --list     print the figures it makes (docs/NAME.png, one a line) and exit
#   --out DIR  copy them into DIR instead of docs/
#   GROUP      only these (default: all): closed_loop fsw_ccsds example microsat campaign
#              magnetics fsw_bdot fdir
# Needs .venv (scripts/setup_env.sh runtime). The closed-loop groups (and fsw_bdot) start a paused
# master node on this machine's loopback (ROS_DOMAIN_ID 42 unless set); 12-13 minutes
# in all measured on a loaded 2-core machine (4-5 for each closed loop), and ~2 each for
# magnetics and fsw_bdot; fdir (in-process, no node) ~10 s.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo"

declare -A FIGURES=(
  [closed_loop]="closed_loop_pointing.png"
  [fsw_ccsds]="fsw_ccsds_pointing.png"
  [example]="example_attitude.png example_rates.png example_torque.png example_invariants.png"
  [microsat]="example_microsat_gyro_imu.png example_microsat_allan_imu.png
              example_microsat_star_tracker_star_tracker.png example_microsat_wheels.png"
  [campaign]="example_campaign_pointing_error.png
              example_campaign_pointing_error_max_rad_vs_initial_angular_velocity_0.png"
  [magnetics]="example_bdot_rates.png example_sun_acquisition.png example_unloading.png"
  [fsw_bdot]="fsw_ccsds_bdot.png"
  [fdir]="fsw_ccsds_fdir.png"
)
ORDER=(closed_loop fsw_ccsds example microsat campaign magnetics fsw_bdot fdir)

out=docs
groups=()
while [ $# -gt 0 ]; do
  case "$1" in
    --list)
      for g in "${ORDER[@]}"; do for f in ${FIGURES[$g]}; do echo "docs/$f"; done; done
      exit 0 ;;
    --out) out=${2:?--out needs a directory}; shift 2 ;;
    -h|--help) sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *)
      if [ -z "${FIGURES[$1]+x}" ]; then
        echo "make_figures.sh: unknown group '$1' (known: ${ORDER[*]})" >&2; exit 2
      fi
      groups+=("$1"); shift ;;
  esac
done
[ ${#groups[@]} -gt 0 ] || groups=("${ORDER[@]}")
if [ ! -x .venv/bin/python ]; then
  echo "make_figures.sh: no .venv here: run scripts/setup_env.sh runtime first" >&2; exit 2
fi
mkdir -p "$out"
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42}
work=$(mktemp -d "${TMPDIR:-/tmp}/sdf_figures.XXXXXX")
trap 'rm -rf "$work"' EXIT
bin=.venv/bin

for g in "${groups[@]}"; do
  echo "make_figures.sh: $g" >&2
  case "$g" in
    closed_loop)  # README "Closing the loop"
      $bin/python examples/attitude_controller.py --stepped --duration 200 \
        --plot "$work/closed_loop_pointing.png" ;;
    fsw_ccsds)  # README "Example: flight software without ROS"
      $bin/python examples/fsw_ccsds_pd.py --lockstep --duration 200 \
        --plot "$work/fsw_ccsds_pointing.png" ;;
    example)  # README "plot"
      $bin/propagate --params-file config/attitude_sim.yaml \
        --commands examples/thruster_burns.yaml --duration 120 --output "$work/example_bag" \
        --overwrite
      $bin/plot "$work/example_bag" --params-file config/attitude_sim.yaml --output "$work" \
        --prefix example ;;
    microsat)  # README "plot", devices
      $bin/propagate --params-file config/microsat.yaml \
        --commands examples/microsat_wheels.yaml --duration 120 \
        --output "$work/microsat_bag" --overwrite
      $bin/plot "$work/microsat_bag" --params-file config/microsat.yaml --output "$work" \
        --prefix example_microsat ;;
    campaign)  # README "Monte Carlo campaigns"
      $bin/montecarlo examples/campaign/campaign.yaml --output "$work/campaign_out"
      $bin/plot "$work/campaign_out/runs.parquet" --output "$work" --prefix example_campaign ;;
    magnetics)  # docs/guide/examples_magnetics.md, in-process (no ROS)
      $bin/python examples/magnetic_closed_loop.py detumble sun unloading --plot "$work" ;;
    fsw_bdot)  # docs/guide/examples_magnetics.md, over CCSDS/UDP in lockstep
      $bin/python examples/fsw_ccsds_bdot.py --lockstep --duration 6800 \
        --plot "$work/fsw_ccsds_bdot.png" ;;
    fdir)  # docs/guide/examples_fdir.md, in-process lockstep (no ROS)
      $bin/python examples/fsw_ccsds_fdir.py --in-process --duration 450 \
        --plot "$work/fsw_ccsds_fdir.png" ;;
  esac
  for f in ${FIGURES[$g]}; do
    if [ ! -f "$work/$f" ]; then
      echo "make_figures.sh: $g did not make $f" >&2; exit 1
    fi
    cp "$work/$f" "$out/$f"
    echo "wrote $out/$f" >&2
  done
done
