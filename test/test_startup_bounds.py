"""The node refuses, at start-up, in one line naming the key with exit code 2 (issue 19),
what it took before: a star tracker noise of 1e300 (it died at the first sample, exit 1,
QuaternionError), a gyro ARW of 1e300 (OverflowError (34)), a device named like a topic
(two-line RCLError) or like its LVLH frame (two parents on /tf), telemetry sent to its own
telecommand port, and a params file with an alias bomb."""

from __future__ import annotations

from startup_helpers import Case, run_all

HEAD = "/**:\n  ros__parameters:\n"
TRACKER = ("    star_tracker_names: [st]\n    star_trackers:\n      st:\n        rate: 10.0\n"
           "        cross_boresight_noise: 1.0e+300\n")
IMU = "    imu_names: [imu]\n    imus:\n      imu:\n        rate: 100.0\n" \
      "        gyro:\n          angle_random_walk: 1.0e+300\n"
NET_WRENCH = "    imu_names: [net_wrench]\n    imus:\n      net_wrench:\n        rate: 100.0\n"
LVLH = ("    orbit:\n      radius: 7.0e+6\n    imu_names: [body_lvlh]\n    imus:\n"
        "      body_lvlh:\n        rate: 100.0\n")
CCSDS = ("    ccsds_udp:\n      enabled: true\n      listen_port: 47123\n"
         "      telemetry_port: 47123\n")
BOMB = "".join(
    [f"    m0: &m0 {{{', '.join(f'k{j}: 1.0' for j in range(10))}}}\n"]
    + [f"    m{k}: &m{k} {{{', '.join(f'k{j}: *m{k - 1}' for j in range(10))}}}\n"
       for k in range(1, 9)])

CASES = {
    "tracker_noise_1e300": (TRACKER, "star_trackers.st.cross_boresight_noise"),
    "gyro_arw_1e300": (IMU, "imus.imu.gyro.angle_random_walk"),
    "imu_named_net_wrench": (NET_WRENCH, "net_wrench"),
    "imu_named_body_lvlh": (LVLH, "body_lvlh"),
    "telemetry_to_itself": (CCSDS, "ccsds_udp.telemetry_port"),
    "alias_bomb": (BOMB, "alias"),
}


def test_absurd_start_up_values_are_one_line_naming_the_key(tmp_path):
    cases = [Case(name, ["--ros-args", "--params-file", "p.yaml", "-r", f"__ns:=/b{i}"],
                  files={"p.yaml": HEAD + body})
             for i, (name, (body, _)) in enumerate(CASES.items())]
    results = run_all(cases, tmp_path)
    for name, (_, key) in CASES.items():
        r = results[name]
        out = r.stderr + r.stdout
        assert r.code == 2, (name, r.code, out[-2000:])
        assert "Traceback" not in out, (name, out[-2000:])
        assert len(r.lines) == 1, (name, r.lines)
        line = r.lines[0]
        assert key in line and len(line) < 400, (name, line)
        assert line.startswith("[attitude_sim] "), (name, line)
