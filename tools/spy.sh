#!/usr/bin/env bash
# `make spy`: lcm-spy (the lcm wheel's) with the project's types jar on its
# class path, so every channel of lcm_types/channels.txt decodes.
#   LCM_URL   default mic_sffr/telemetry/telemetry_types.py DEFAULT_URL (LCM's group, ttl=0)
#   MIC_NETNS_PID  run inside the network namespace of this process, via
#             nsenter; default: the namespace of the newest live `make run`
#             (tools/join-stack), else this host's namespace
#   MIC_BUILD_DIR  build folder holding lcm_types/mic_lcm_types.jar
# lcm-spy is a Swing GUI: it needs a display (DISPLAY, or Xvfb). Without one
# use the terminal monitor: .venv/bin/python -m mic_sffr.live.monitor
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
py=$top/.venv/bin/python
build=${MIC_BUILD_DIR:-$top/build/firmware}
jar=$build/lcm_types/mic_lcm_types.jar
url=${LCM_URL:-$("$py" -c "from mic_sffr.telemetry import telemetry_types as t; print(t.DEFAULT_URL)")}
site=$("$py" -c 'import lcm, os; print(os.path.dirname(os.path.dirname(lcm.__file__)))')
spy=$site/bin/lcm-spy
[ -f "$jar" ] || { echo "spy: $jar not found (run \`make build\`; it needs javac)" >&2; exit 1; }
[ -x "$spy" ] || { echo "spy: $spy not found (the lcm wheel of requirements.txt)" >&2; exit 1; }
if [ -z "${DISPLAY:-}" ]; then
  echo "spy: lcm-spy is a GUI and needs a display (DISPLAY is unset)." >&2
  echo "     Run it under X (ssh -X, or xvfb-run), or use the terminal monitor:" >&2
  echo "     .venv/bin/python -m mic_sffr.live.monitor --url '$url'" >&2
  exit 1
fi
echo "spy: lcm-spy on $url with $jar (needs a display: DISPLAY=$DISPLAY)"
cmd=(env CLASSPATH="$jar" "$spy" --lcm-url="$url")
# the running stack's namespace (or MIC_NETNS_PID's) through tools/join-stack, else this host's
if [ "${MIC_NETNS:-}" != 1 ] && "$top"/tools/join-stack true 2>/dev/null; then
  exec "$top"/tools/join-stack "${cmd[@]}"
fi
exec "${cmd[@]}"
