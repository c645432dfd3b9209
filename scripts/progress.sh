# Sourced by scripts/setup_env.sh and scripts/build_interfaces.sh: long set-up steps say what
# they are at, at least every 10 s (SETUP_PROGRESS_INTERVAL), on stderr.

# The time since the set-up began (the first script that sourced this file), m:ss.
export SETUP_STARTED=${SETUP_STARTED:-$(date +%s)}
progress_elapsed() {
  local s=$(($(date +%s) - SETUP_STARTED))
  printf '%d:%02d' $((s / 60)) $((s % 60))
}

# with_progress WHAT LOG TOTAL COUNTED CMD...: runs CMD with its stdout and stderr appended to
# LOG and, every 10 s while it runs, prints WHAT and the time so far; with TOTAL > 0 also how
# many of LOG's lines so far match the grep pattern COUNTED (out of TOTAL), the last
# percentage make printed ("[ 42%]", which counts every build step, not only compiling) and
# the time left at the rate so far. On failure prints LOG's last 40 lines and returns CMD's
# status.
with_progress() {
  local what=$1 log=$2 total=$3 counted=$4
  shift 4
  "$@" >> "$log" 2>&1 &
  local pid=$! t0=$SECONDS every=${SETUP_PROGRESS_INTERVAL:-10} status=0 count percent left
  local next=$every
  while kill -0 "$pid" 2>/dev/null; do
    sleep 1
    kill -0 "$pid" 2>/dev/null || break
    [ $((SECONDS - t0)) -ge "$next" ] || continue
    next=$((SECONDS - t0 + every))
    if [ "$total" -gt 0 ]; then
      count=$(grep -c -- "$counted" "$log" || true)
      percent=$(grep -o '^\[ *[0-9]*%\]' "$log" | tail -n 1 | tr -dc 0-9 || true)
      left=""
      if [ "${percent:-0}" -gt 0 ] && [ "$percent" -lt 100 ]; then
        left=$(( (SECONDS - t0) * (100 - percent) / percent ))
        left=", about $((left / 60)) min $((left % 60)) s left at this rate"
      fi
      echo "      $what: $count of $total, ${percent:-0}% of the build" \
           "($(progress_elapsed) in all$left)" >&2
    else
      echo "      $what ($(progress_elapsed) in all)" >&2
    fi
  done
  wait "$pid" || status=$?
  if [ "$status" != 0 ]; then
    tail -n 40 "$log" >&2
    echo "failed: $what (exit $status); full log: $log" >&2
  fi
  return "$status"
}
