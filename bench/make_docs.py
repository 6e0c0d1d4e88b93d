"""Write docs/benchmarks.md from the measured results in bench/results/*.json.

    python bench/make_docs.py [--results bench/results] [--out docs/benchmarks.md] [--check]

One section per results file, the figures straight from its JSON, so the page never
disagrees with the raw numbers; the prose here only says what each benchmark measures,
how to rerun it and what it is held against. A results file without a section of its own
is still listed, so a new benchmark is never silently left out. `--check` writes nothing
and exits 1 when the page is out of date.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"
OUT = ROOT / "docs" / "benchmarks.md"


def num(x, digits: int = 1) -> str:
    """A figure for a table: '-' when absent, thousands grouped by a space."""
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int) or (isinstance(x, float) and x.is_integer() and digits == 0):
        return f"{int(x):,}".replace(",", " ")
    text = f"{x:,.{digits}f}".replace(",", " ")
    return text


def pct(x, digits: int = 2) -> str:
    return "-" if x is None else f"{100 * x:.{digits}f} %"


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out


def machine(d: dict) -> str:
    m = d.get("machine") or {}
    if not m:
        return "machine not recorded"
    return f"{m.get('cpu', '?')}, {m.get('cores', '?')} cores, Python {m.get('python', '?')}, {m.get('system', '?')}"


# ---- one renderer per results file ---------------------------------------------------
def codec(d: dict) -> list[str]:
    rows = [[name, num(d[key]["best"], 2), num(d[key]["median"], 2), "<= 5 µs"]
            for name, key in (("encode", "encode_us"), ("decode", "decode_us"))]
    return [f"Per packet, best and median of {d['repeats']} x {num(d['n'])} packets.", "",
            *table(["", "best (µs)", "median (µs)", "target"], rows)]


def command_latency(d: dict) -> list[str]:
    rows = []
    for r in d["results"]:
        lat = r["latency_us"]
        rows.append([num(r["rate_hz"], 0), num(r["sent"]), pct(r["delivery"]), num(lat["p50"], 0), num(lat["p99"], 0),
                     num(lat["p99.9"], 0), num(lat["max"], 0), num(r.get("worst_second_p99_us"), 0),
                     num(r.get("sender_overruns")), "p99 <= 1 000 µs"])
    return [f"A scripted cockpit to `homie-robot --sim` on one host, {num(d['seconds'], 0)} s per rate; t_recv - t_send "
            "of every accepted packet (one clock), pooled from the raw samples the robot publishes once a second.", "",
            *table(["rate (Hz)", "sent", "delivered", "p50 (µs)", "p99 (µs)", "p99.9 (µs)", "max (µs)",
                    "worst second's p99 (µs)", "sender overruns", "target"], rows),
            "", "![command latency](../bench/results/command_latency.png)"]


def stages(d: dict) -> list[str]:
    rows = [[label, num(d[key]["best"], 1), num(d[key]["median"], 1)]
            for label, key in (("sender: record one sent packet", "sent_us"),
                               ("cockpit: join one state message's echo", "on_state_us"),
                               ("summary of the window (what the page shows)", "summary_us")) if key in d]
    return ["The cost of the always-on command-path timestamps ([probes.md](probes.md)).", "",
            *table(["step", "best (µs)", "median (µs)"], rows)]


def devices(d: dict) -> list[str]:
    t = d.get("targets", {})
    target = f"arms >= {num(t.get('arms_valid_hz'), 0)}/s, hands >= {num(t.get('hands_valid_hz'), 0)}/s"
    rows, dev_rows = [], []
    for r in d["runs"]:
        rows.append([f"{num(r['cockpit_rate_hz'], 0)} Hz", f"{num(r['accepted_hz'])}/s", f"{num(r['arms_valid_hz'])}/s",
                     f"{num(r['hands_valid_hz'])}/s", f"{num(r['loco_valid_hz'])}/s", f"{num(r['new_arm_values_hz'], 0)}/s",
                     f"{num(r['new_hand_values_hz'], 0)}/s", num(r.get("rejected")), r.get("mode", "-"), target])
        dr = r.get("device_rates_in_cockpit", {})
        exo = dr.get("exo", {}).get("hz")
        exo = ", ".join(num(x) for x in exo) if isinstance(exo, list) else num(exo)
        dev_rows.append([f"{num(r['cockpit_rate_hz'], 0)} Hz", exo, num(dr.get("left_glove", {}).get("hz")),
                         num(dr.get("right_glove", {}).get("hz")), num(dr.get("pedals", {}).get("hz"))])
    return [f"Every cockpit device emulated (14 XL330 with the wire-time model and a {num(d.get('exo_wire_ms'), 0)} ms "
            "latency timer, two gloves at 300 Hz, pedals at 500 Hz), the cockpit driving `homie-robot --sim` on the same "
            f"machine, {num(d['seconds'], 0)} s per send rate. \"New readings\" counts packets whose arm (hand) values "
            "changed from the previous one: how often fresh device data reaches the robot.", "",
            *table(["cockpit send rate", "accepted by the robot", "arms valid", "hands valid", "loco valid",
                    "new arm readings", "new hand readings", "rejected", "mode", "target"], rows),
            "", "Device read rates inside the cockpit during the same runs (Hz; the two cores are shared with the "
            "robot's physics):", "",
            *table(["cockpit send rate", "exoskeleton", "left glove", "right glove", "pedals"], dev_rows)]


def exo(d: dict) -> list[str]:
    rdt = any("rdt_us" in r for r in d["exo"])  # Return Delay Time, where the results name it
    rows = [[f"{num(r['baud'] / 1e6, 0)} Mbps", r["method"], "none (no wire model)" if r["latency_timer_ms"] is None
             else f"{num(r['latency_timer_ms'], 0)} ms", *([f"{num(r.get('rdt_us', 0), 0)} µs"] if rdt else []),
             num(r["hz"]), num(r["failures"]), pct(r["cpu_core_fraction"], 0)] for r in d["exo"]]
    loops = d.get("loop_cpu", [])
    by_method = any("method" in r for r in loops)  # bench_exo.py names the group read since it runs Sync too
    loop = [[r["port"], *([r.get("method", "fast")] if by_method else []), num(r["hz"]), pct(r["cpu_core_fraction"], 0)]
            for r in loops]
    sdk = d.get("sdk", {})
    out = [f"The exoskeleton driver (`ExoArms`, the real dynamixel-sdk {sdk.get('version', '?')}) reading 14 emulated "
           f"XL330s, {num(d['seconds'], 0)} s per setting ([devices.md](devices.md) §1.7). Target at 1 Mbps: "
           f"{num(d.get('target_hz_1mbps'), 0)} Hz.", "",
           *table(["baud", "group read", "latency timer", *(["Return Delay Time"] if rdt else []), "reads/s",
                   "failures", "CPU (one core)"], rows)]
    if loop:
        out += ["", "The SDK's port against homie's (`WaitingPort`, [devices.md](devices.md) §2.2), at the same read "
                "rate:", "", *table(["port", *(["group read"] if by_method else []), "reads/s", "CPU (one core)"], loop)]
    return out


def loco_tick(d: dict) -> list[str]:
    p, late = d["policy_step_us"], d["tick_start_late_us"]
    rows = [["observation + inference per tick", num(p["p50"], 0), num(p["p99"], 0), num(p["max"], 0), "p99 <= 1 000 µs"],
            ["50 Hz tick start, late by", num(late["p50"], 0), num(late["p99"], 0), num(late["max"], 0), ""]]
    return [f"π_loco in the robot's 50 Hz loop with the MuJoCo G1 ([locomotion.md](locomotion.md)); "
            f"{num(d['overruns'])} overruns in {num(d['ticks_timed'])} ticks.", "",
            *table(["", "p50 (µs)", "p99 (µs)", "max (µs)", "target"], rows)]


def shared_world(d: dict) -> list[str]:
    rows = [[name, num(r["p50_us"] / 1000, 2), num(r["p99_us"] / 1000, 2), f"{num(r['realtime_factor'])} x"]
            for name, r in d["results"].items()]
    return [f"Physics per 50 Hz control period (10 MuJoCo steps, harness on, arms reaching), best median of "
            f"{d['repeats']} x {num(d['periods'])} periods ([handover.md](handover.md)). The two-robot world costs "
            f"{num(d['ratio'], 2)} times one robot.", "",
            *table(["world", "p50 (ms)", "p99 (ms)", "real time"], rows)]


def video(d: dict) -> list[str]:
    out = []
    p = d.get("pattern")
    if p:
        g, e = p["glass_to_glass_ms"], p["encode_ms"]
        w, h = p["size"]
        out += [f"Pattern source, {w}x{h} at {num(p['fps_target'], 0)} fps, JPEG quality {p['quality']}, "
                f"{num(p['seconds'], 0)} s: {num(p['fps_delivered'])} fps delivered ({p['frames']} frames, "
                f"{p['corrupt']} corrupt, {p['stamps_matching']} stamps read back from the pixels matching), "
                f"{num(p['bytes_per_frame']['mean'] / 1024, 0)} KiB per frame.", "",
                *table(["stage", "p50 (ms)", "p95 (ms)", "p99 (ms)", "max (ms)"], [
                    [label, num(s["p50"], 2), num(s["p95"], 2), num(s["p99"], 2), num(s["max"], 2)]
                    for label, s in (("waiting for the encoder", p["wait_for_encoder_ms"]), ("JPEG encode", e),
                                     ("transport and decode", p["transport_and_decode_ms"]), ("glass to glass", g))])]
    r = d.get("render")
    if r:
        out += ["", f"Sim camera: {num(r['render_fps'])} fps rendering alone ({r['frames']} frames, p50 "
                f"{num(r['render_ms']['p50'])} ms, p95 {num(r['render_ms']['p95'])} ms a frame, Mesa's CPU renderer)."]
    s = d.get("sim")
    if s:
        out += ["", f"Sim source with the robot running: {num(s['fps_delivered'])} fps delivered, glass to glass p50 "
                f"{num(s['glass_to_glass_ms']['p50'])} ms, p95 {num(s['glass_to_glass_ms']['p95'])} ms; the state was "
                f"{num(s['state_age_at_capture_ms']['p50'])} ms old at capture (p50), "
                f"{num(s['bytes_per_frame_mean'] / 1024, 0)} KiB per frame."]
    return out


def train_loco(d: dict) -> list[str]:
    rows = [[s["setting"], f"{s['epochs']} x {s['minibatches']}", "yes" if s["symmetry"] else "no", s["torch_threads"],
             num(s["collect_steps_per_s"], 0), num(s["update_us_per_step"], 0), num(s["end_to_end_steps_per_s"], 0)]
            for s in d["settings"]]
    ph = d.get("physics", {})
    return [f"`homie-train-loco`'s iteration, {d['envs']} envs, torch {d.get('torch', '?')} "
            "([training.md](training.md); the analysis: [research-log.md](research-log.md), \"Throughput\"). "
            "Target: 5 000 env steps/s end to end.", "",
            *table(["learner setting", "epochs x minibatches", "symmetry", "torch threads", "collection (env steps/s)",
                    "update (µs per env step)", "end to end (env steps/s)"], rows),
            "", f"MuJoCo alone (`mujoco.rollout`): {num(ph.get('rollout_steps_per_s'), 0)} env steps/s; with "
            f"observations, rewards and resets: {num(ph.get('env_step_steps_per_s'), 0)}; batched inference "
            f"{num(ph.get('inference_us_per_step'))} µs per env step."]


def auto(d: dict) -> list[str]:
    rows = []
    for key in sorted(k for k in d if k.endswith("_threads")):
        r = d[key]
        *variant, threads, _ = key.split("_")  # now_1_threads; older files: 1_threads
        name = {"now": "grid + keypoints + clock", "first": "grid (the first checkpoints)"}.get(variant[0] if variant else "", "grid")
        rows.append([name, threads, num(r["train_step_ms"]["median"], 0), num(r["train_step_ms"]["best"], 0),
                     num(r["inference_ms"]["median"]), num(r["inference_ms"]["best"])])
    return [f"π_auto, torch {d.get('torch', '?')} ([pi-auto.md](pi-auto.md)); {d.get('note', '')}", "",
            *table(["network", "torch threads", "train step, batch 32, median (ms)", "best (ms)",
                    "inference, median (ms)", "best (ms)"], rows)]


def policy_loop(d: dict) -> list[str]:
    ms = d["inference_ms"]
    return [f"`homie-policy` with `{d['checkpoint']}` for {num(d['seconds'], 0)} s beside `homie-robot --sim --scene "
            "pick-place` and `homie-video --source sim` on the same machine, one torch thread "
            "([pi-auto.md](pi-auto.md)).", "",
            *table(["inferences", "p50 (ms)", "p99 (ms)", "overruns of the 10 Hz schedule"],
                   [[num(d["inferences"], 0), num(ms["p50"]), num(ms["p99"]), num(d["overruns"], 0)]])]


def eval_loco(d: dict) -> list[str]:
    s, c = d["summary"], d["config"]
    ms = lambda k, digits=3: f"{num(s[k]['mean'], digits)} ± {num(s[k]['std'], digits)}"
    policy = Path(str(d.get("policy", "?"))).name  # the file's name only: where it lay is the machine's business
    out = [f"`homie-robot eval-loco` of `{policy}` (HOMIE's released checkpoint: test data, not in this repository), "
           f"{s['episodes']} episodes of {num(c['episode_s'], 0)} s, seed "
           f"{d.get('seed', '?')}, curriculum ratio {num(c['curriculum_ratio'])} ([locomotion.md](locomotion.md)).", "",
           *table(["metric", "result"], [["survival", pct(s["survival"], 1)], ["living time (s)", ms("living_time_s")],
                                         ["vx error (m/s)", ms("vx_error")], ["yaw rate error (rad/s)", ms("yaw_error")],
                                         ["height error (m)", ms("height_error")]])]
    sweep = d.get("squat_sweep")
    if sweep:
        out += ["", "Squat sweep, zero velocity, arms at rest:", "",
                *table(["height command (m)", *[num(p["command"], 2) for p in sweep]],
                       [["reached (m)", *[num(p["reached"], 3) for p in sweep]],
                        ["knee (rad)", *[num(p["knee"], 2) for p in sweep]],
                        ["survived", *[num(p["survived"]) for p in sweep]]])]
    return out


def flood(d: dict) -> list[str]:
    what = {"mac": "forged packets in the holder's name with a guessed secret (each refused by its tag)",
            "crc": "plain packets with a broken CRC"}.get(d.get("kind", "crc"), d.get("kind"))
    return [f"`homie-robot --sim` ({d['policy']} π_loco) held by a valid 250 Hz stream, flooded with {what} "
            "([safety.md](safety.md)).", "",
            *table(["flood (packets/s)", "sent", "counted as rejected", "loop before (Hz)", "loop during (Hz)", "mode after"],
                   [[num(d["flood_rate"], 0), num(d["flood_sent"], 0), num(d["flood_counted"], 0),
                     num(d["loop_hz_before"]), num(d["loop_hz_during"]), d["mode_after"]]])]


def linkemu(d: dict) -> list[str]:
    wg, cut = d["wifi_good"], d["cut_to_hold_ms"]
    return ["The Wi-Fi link emulator between two network namespaces, and link cuts to a `homie-robot --sim` driven "
            "by a scripted cockpit through it ([networking.md](networking.md) §5, [safety.md](safety.md)).", "",
            *table(["figure", "result"], [
                ["clean link RTT, median / p99 (ms)", f"{num(d['clean_rtt_ms']['median'], 3)} / {num(d['clean_rtt_ms']['p99'], 3)}"],
                ["wifi-good RTT median, one way median, IQR (ms)",
                 f"{num(wg['rtt_median_ms'], 2)}, {num(wg['one_way_median_ms'], 2)}, {num(wg['one_way_iqr_ms'], 2)}"],
                ["8 Mbit/s cap, 20 offered (Mbit/s)", num(d["cap8_mbit_at_20_offered"], 2)],
                [f"link cut -> hold, from the last accepted command, {len(cut['trials'])} cuts (ms)",
                 f"median {num(cut['median'])}, worst {num(cut['worst'])}"],
            ])]


def sigterm(d: dict) -> list[str]:
    return [f"SIGTERM to exit, beside {d['load_processes']} CPU-bound processes, worst of {len(d['rounds'])} rounds "
            "([safety.md](safety.md)).", "",
            *table(["process", "worst (s)"], [[k, num(v, 2)] for k, v in sorted(d["worst_s"].items())])]


def chaos(d: dict) -> list[str]:
    faults = ", ".join(f"{k} {v}" for k, v in sorted(d["faults"].items()))
    mem, loop = d["robot_rss_mb"], d["loop_hz"]
    modes = ", ".join(f"{k} {100 * v / d['states_checked']:.0f} %" for k, v in sorted(d["modes"].items(), key=lambda kv: -kv[1]))
    return [f"{num(d['minutes'], 0)} minutes of `homie-robot --sim` (shipped π_loco, no harness) driven by the wave "
            f"script, under random faults, seed {d['seed']} ([safety.md](safety.md)).", "",
            *table(["figure", "result"], [
                ["faults injected", f"{d['faults_total']} ({faults})"],
                ["cockpit sessions / video sessions", f"{d['cockpit_sessions']} / {d['video_sessions']}"],
                ["states checked", f"{d['states_checked']} ({modes})"],
                ["invariant violations", str(d["violations"])],
                ["largest arm target step (rad per tick)", f"{num(d['max_arm_target_step_rad_per_tick'], 3)} "
                                                          f"(limit {num(d['slew_limit_rad_per_tick'], 3)})"],
                ["control loop, 10 s windows (Hz)", f"median {num(loop['p50'])}, worst {num(loop['min'])}"],
                ["robot RSS (MB)", f"{num(mem['first'], 0)} at the start, {num(mem['last'], 0)} at the end, "
                                   f"max {num(mem['max'], 0)}"],
            ]), "", "![chaos](../bench/results/chaos.png)"]


def sim_demo_loaded(d: dict) -> list[str]:
    runs = d["runs"]
    rows = [[str(i + 1), "ok" if r["ok"] else "failed", num(r["to_lease_s"]) if r["to_lease_s"] else "-",
             num(r["total_s"]), str(r["sent"])] for i, r in enumerate(runs)]
    return [f"README command 1's demo (`deploy/launch/sim-demo.sh`: `homie-robot --sim` and the wave script), "
            f"{len(runs)} times in a row beside {d['load']} busy loops (plus whatever else ran, see below): "
            f"{d['succeeded']} of {len(runs)} succeeded.", "",
            *table(["run", "result", "lease acquired after (s)", "done after (s)", "packets sent"], rows)]


def startup(d: dict) -> list[str]:
    rows = []
    for name, label in (("compile", "compiled from XML (no cache)"), ("cached", "from the compiled-model cache")):
        r = d[name]
        f, ph = r["first_state_s"], r["phases_median_s"]
        rows.append([label, num(f["median"], 2), f"{num(f['min'], 2)}-{num(f['max'], 2)}",
                     ", ".join(f"{k} {num(v, 2)}" for k, v in ph.items())])
    return [f"`homie-robot --sim` (shipped π_loco) from the command to its first state, {d['repeat']} starts each, "
            "alternating; the robot's own split of its part ([operator-page.md](operator-page.md)).", "",
            *table(["model", "first state, median (s)", "range (s)", "phases, median (s)"], rows)]


def fpv_page(d: dict) -> list[str]:
    rows = [[name, num(r["shown_fps"], 2), num(r.get("published_fps")), num(r["glass_to_shown_ms"]["p50"]),
             num(r["glass_to_shown_ms"]["p95"]), num(r["robot_rtf_median"], 2)] for name, r in d["runs"].items()]
    return [f"The sim FPV at {d['size']}, {num(d['fps_asked'], 0)} fps asked, JPEG quality {d['quality']}, shown by "
            "headless Chromium on the operator page while `homie-robot --sim` runs; the camera with its simplified "
            "meshes (the default) and with the full ones, one after the other ([video.md](video.md)). Shown: the "
            "frames the page painted, by its own clock; published: the camera's sequence numbers over the time "
            "between two status requests (which reads a little low).", "",
            *table(["camera meshes", "shown (fps)", "published by the camera (fps)", "capture -> shown p50 (ms)", "p95 (ms)",
                    "robot x real time"], rows)]


def arm_rate(d: dict) -> list[str]:
    rows = []
    for name, label in (("tick, 500 Hz", "once per 50 Hz tick, 500 Hz physics (first)"),
                        ("newest, 500 Hz", "before every 500 Hz physics step, the newest packet (session 17)"),
                        ("in turn, 1 kHz", "before every 1 kHz physics step, each packet in turn (now)")):
        r = d["results"][name]
        sp = r["sent_to_pd_ms"]
        rows.append([label, f"{r['applied']} ({pct(r['applied_share'], 2)})", str(r["missed"]), num(sp["p50"], 2),
                     num(sp["p99"], 2), num(sp["max"], 2), num(r["device_to_sent_p99_ms"], 2),
                     num(r["device_to_pd_p99_bound_ms"], 2)])
    return [f"A cockpit at {num(d['rate_hz'], 0)} Hz (wave script) into `homie-robot --sim` on the shipped π_loco, "
            "three ways one after the other in one run: arm targets applied once per tick; before every physics step "
            "from the newest packet; before every physics step at 1 kHz from each packet in turn "
            "(`--physics-hz 1000 --arm-catch-up-ms 20`, the defaults). Reached: the driving cockpit's packets whose "
            "arm values reached the PD; missed: those between them, by sequence number, that never did. Sent -> PD "
            "is the robot's own figure of every packet that reached it ([architecture.md](architecture.md)).", "",
            *table(["arm targets applied", "packets that reached the PD", "missed", "sent -> PD p50 (ms)", "p99 (ms)",
                    "max (ms)", "device -> sent p99 (ms)", "device -> PD p99, at most (ms)"], rows)]


def g1_dds(d: dict) -> list[str]:
    rows = [[name, num(c["sdk_encode_us"], 1), num(c["homie_encode_us"], 1), num(c["sdk_decode_us"], 1),
             num(c["homie_decode_us"], 1)] for name, c in d["codec"].items()]
    rt, ws, sdk = d["round_trip"], d["whole_stack"], d["sdk_client"]
    legs = [[label, num(rt[key]["p50"] / 1e3, 3), num(rt[key]["p99"] / 1e3, 3)] for key, label in (
        ("state_leg_us", "rt/lowstate written -> arrived at the client"),
        ("command_leg_us", "the answer written -> taken by the next physics step (the PD)"),
        ("round_trip_us", "rt/lowstate written -> its answer at the PD"))]
    cpu = ws["cpu_core_fraction"]
    return ["The G1's messages encoded and decoded with their CRC, Unitree's SDK against homie's numpy layouts "
            "(in-process, µs per message):", "",
            *table(["message", "SDK encode + CRC", "homie encode + CRC", "SDK decode + CRC", "homie decode + CRC"], rows),
            "", f"Over loopback DDS: a client written only with Unitree's SDK read `homie-robot --sim --dds`'s "
            f"rt/lowstate at {num(sdk['lowstate_hz'], 1)} Hz. A client answering each state at once "
            f"(`bench/g1_dds_echo.py`, {num(rt['states_received_hz'], 1)} Hz received):", "",
            *table(["leg", "p50 (ms)", "p99 (ms)"], legs), "",
            f"The whole stack (the DDS simulator, `homie-robot --backend unitree` on the shipped π_loco, a cockpit at "
            f"500 Hz): the backend published rt/lowcmd at {num(ws['lowcmd_published_hz'], 1)} Hz (interval p50 "
            f"{num(ws['lowcmd_interval_ms']['p50'], 2)} ms, p99 {num(ws['lowcmd_interval_ms']['p99'], 2)} ms, as a "
            f"third participant on the wire counted them) and "
            f"the simulator took {num(ws['lowcmd_taken_per_sim_s'], 0)} rt/lowcmd per simulated second "
            f"({num(ws['sim_steps_per_sim_s'], 0)} physics steps; {ws['bad_crc']} bad CRC); CPU, in cores: simulator "
            f"{num(cpu['sim'], 2)}, robot service {num(cpu['robot'], 2)}, cockpit {num(cpu['cockpit'], 2)} "
            "([g1.md](g1.md))."]


def fleet_scale(d: dict) -> list[str]:
    rows = []
    for r in d["results"]:
        cpu = r["cpu_core_fraction"]
        rows.append([str(r["robots"]), num(r["command_p50_ms_median"], 2), num(r["command_p99_ms_median"], 2),
                     num(r["command_p99_ms_worst"], 2), pct(r["delivery_worst"], 2), num(r["state_hz_min"], 1),
                     num(cpu["router"], 2), num(cpu["robots"], 2), num(cpu.get("cockpits", float("nan")), 2)])
    return [f"N robots (`--backend kinematic`: the whole robot service without physics), each driven by its own "
            f"cockpit at {num(d['rate_hz'], 0)} Hz for {num(d['seconds'], 0)} s, and one viewer of every state, all "
            "Zenoh clients of one `homie-router` on this machine ([networking.md](networking.md)). Command figures "
            "are the cockpits' echo-based sent -> received; delivery is the packets a robot accepted over those its "
            "cockpit sent.", "",
            *table(["robots", "p50 median robot (ms)", "p99 median robot (ms)", "p99 worst robot (ms)",
                    "delivery, worst robot", "state rate, slowest robot (Hz)", "CPU router (cores)",
                    "CPU robot services", "CPU cockpits"], rows),
            "", "![command latency and delivery against the number of robots](../bench/results/fleet_scale.png)"]


def handover_loaded(d: dict) -> list[str]:
    runs = d["runs"]
    rows = [[str(i + 1), "in g1b's hand" if r["ok"] else "dropped", num(r["seconds"]),
             f"{num(r['rtf_median'], 3)} (min {num(r['rtf_min'], 3)})"] for i, r in enumerate(runs)]
    return [f"`deploy/launch/handover.sh` (both scripts on the world's simulated clock, `--clock sim`), "
            f"{len(runs)} times beside {d['load']} busy loops: the apple in g1b's left hand as the scripts end in "
            f"{d['succeeded']} of {len(runs)}, judged from the published world state ([handover.md](handover.md)).", "",
            *table(["run", "apple", "seconds", "simulation x real time, median (min)"], rows)]


def suite(d: dict) -> list[str]:
    rows = []
    for name, r in d["results"].items():
        lat, v = r["latency_ms"], r.get("video")
        rows.append([name, num(r["sent"]), pct(r["delivery"]), num(lat["p50"], 2), num(lat["p99"], 2),
                     num(lat["p99.9"], 2), num(lat["max"], 2), num(r["watchdog_trips"]),
                     num(v["fps"]) if v else "-",
                     f"{num(v['glass_to_decoded_ms']['p50'])} / {num(v['glass_to_decoded_ms']['p95'])}" if v else "-"])
    return [f"`python bench/run_suite.py`, {num(d['seconds'], 0)} s per scenario, commands at 1 kHz; one-way t_recv - "
            "t_send of every accepted packet, one host and so one clock ([probes.md](probes.md); the link scenarios "
            "run through the Wi-Fi link emulator, [networking.md](networking.md) §5).", "",
            *table(["scenario", "commands sent", "delivered", "p50 (ms)", "p99 (ms)", "p99.9 (ms)", "max (ms)",
                    "watchdog trips", "FPV fps", "FPV glass to decoded p50 / p95 (ms)"], rows),
            "", "![suite](../bench/results/suite/suite.png)"]


# What the JSON does not say: when, and what the figure means next to the others.
NOTES = {
    "command_latency.json": "Measured 2026-12-13. The 250 Hz max is one scheduling stall. Running the communication "
    "threads under SCHED_FIFO ([networking.md](networking.md) §6) is what brought the 1 kHz p99 from about 1.7 ms to "
    "about 0.2 ms on these two cores.",
    "codec.json": "Measured 2026-12-13.",
    "devices.json": "The exoskeleton reads at about 330-360 Hz in the full system, against about 455 Hz alone "
    "(below): the two cores are shared with the robot's physics and other work.",
    "shared_world.json": "Measured 2026-12-14, machine otherwise idle. The handover world uses elliptic friction "
    "cones; with MuJoCo's default cones it took 4.3 ms.",
    "video.json": "With shadows, reflections and anti-aliasing on, the sim camera takes about 440 ms a frame.",
    "train_loco.json": "Measured with the feet-only model, the training run paused, best of 2 iterations after a "
    "warm-up; the Dex3-1 hands and self-collisions that `configs/g1.toml` switched on later cost 12 % end to end "
    "(2 134 -> 1 877 env steps/s).",
    "eval_loco_homie_deploy.json": "Measured with the simulator's targets unclipped; with the clip it had been "
    "100 %, 0.086, 0.268 and 0.019.",
    "sim_demo_loaded.json": "Measured 2026-12-21 with a π_loco training run (one MuJoCo and one torch thread) as a "
    "fourth CPU-bound process: two per core. A cockpit now waits for its robot until Ctrl-C; it used to give up "
    "after 10 s, which is how this command failed before ([operator-page.md](operator-page.md)).",
    "startup.json": "Measured 2026-12-21 with the training run paused and the machine's file cache warm. On a "
    "cold or busy machine the compile took 5-12 s (and the cockpit used to give up after 10 s); what is left beside "
    "the phases is the interpreter, the imports and the first tick.",
    "fpv_page.json": "Measured 2026-12-24 (session 18) with the training run paused and the robot's physics at 1 kHz. "
    "The camera published all but one or two of its 30 frames a second (one late tick at the start, one tick with no "
    "newer robot state: such a tick now asks again every 2 ms until the next); the page painted 29.99-30.00 fps, "
    "its clock's resolution a frame in the run. Session 17, on the same host busier, showed 29.3-29.4 fps at p95 "
    "90-104 ms after three changes: one frame decoded at a time (the page used to set the image anew while one "
    "still loaded, aborting it: 20.2 of 24.4 shown), the pelvis, palms and torso welded so they simplify too "
    "(57 000 triangles for 77 000), and the cockpit relaying JPEGs without decoding them.",
    "arm_rate.json": "Measured 2026-12-24 (session 18) with the training run paused. Once per tick, 9 packets in 10 "
    "never reached the PD (a newer one came before the next tick). From the newest packet before every 500 Hz "
    "physics step, a packet is lost now and then when two land within one 2 ms step: 0-5 a run with nothing else "
    "running, 9 beside the π_loco training run, 38 (99.04 %) beside π_auto's. Taken in turn at 500 Hz those come "
    "too, but a queue that forms at 500 Hz into 500 Hz drains only when the cockpit leaves a gap (session 17: p99 "
    "up to 5.7 ms; here p50 6.8 ms with 20 ms allowed). At 1 kHz the PD outpaces the cockpit two to one and a "
    "queue drains at once: 0 missed in each of six runs (two beside a training run), sent -> PD p99 1.6-2.7 ms, "
    "device -> PD p99 at most 1.7-2.9 ms. The robot takes packets in turn only while its PD steps at least 1.5 "
    "times as often as they arrive, so a faster cockpit (or the G1's 500 Hz rt/lowcmd) gets the newest instead of "
    "a queue, and from the newest packet as teleop begins: before, the packets of the engage ramp were replayed "
    "then, up to 20 ms late (the max of 20 ms in the first four runs). What is left of the max, 11-12 ms once a "
    "run, is a stall of the control thread as the cockpit begins to drive (cause not found). 1 kHz costs the "
    "robot service 0.10 of a core for 0.06.",
    "fleet_scale.json": "Measured 2026-12-24 (session 18) with the training run paused (session 15's run, on an "
    "older kernel: N = 4 p99 2.2 ms, N = 8 29 ms at 88.5 %). Each robot and its cockpit cost about "
    "0.17 of a core together (robot service 0.09, cockpit at 250 Hz 0.09), the router about 0.02 per robot: at 8 "
    "robots the two cores are full, and the queueing is what the latency shows; the router itself is not the "
    "limit. No one hot spot: of a robot service's 0.09, the thread that takes the packets is 0.04 (judging one, "
    "`CommandIntake.offer`, is 36 µs: 0.009 of a core at 250 Hz), the 50 Hz loop 0.02, Zenoh's own threads 0.03; a "
    "Zenoh callback in place of the channel and its thread saved nothing. A machine that keeps every robot within "
    "2x of one robot needs roughly a quarter of a core per robot and cockpit, with headroom: 8 robots want 4 cores "
    "or more.",
    "g1_dds.json": "Measured 2026-12-21 (session 15) with the training run paused, in a slow spell of this shared "
    "machine: an hour earlier the same codec measured 13 and 11 µs (homie) against 499 and 270 µs (SDK) for the "
    "encodes, and the whole stack 0.27 / 0.44 / 0.12 cores. The command leg is mostly the wait "
    "for the simulator's next 2 ms physics step, which takes the newest command: of the backend's 500 commands a "
    "second about 7 % are overtaken by a newer one before a step takes them, as on any motor side that samples its "
    "input.",
    "handover_loaded.json": "Measured 2026-12-21 beside a π_loco training run as the fourth CPU-bound process (two "
    "per core). Here the two-robot world kept close to real time even so (4.5 ms of physics per 20 ms period); the "
    "simulated clock is what keeps the scripts in step when it does not.",
    "suite/suite.json": "The background training run was paused for the measurement (load average about 1). What the "
    "figures mean against the targets: [probes.md](probes.md).",
}

# (results file relative to RESULTS, title, command, renderer)
SECTIONS = [
    ("codec.json", "Command packet codec", "python bench/bench_codec.py --json bench/results/codec.json", codec),
    ("command_latency.json", "Command latency", "python bench/bench_command_latency.py --duration 30 "
     "--json bench/results/command_latency.json --plot bench/results/command_latency.png", command_latency),
    ("suite/suite.json", "The benchmark suite", "python bench/run_suite.py --duration 20", suite),
    ("stages.json", "Command-path timestamps", "python bench/bench_stages.py --json bench/results/stages.json", stages),
    ("devices.json", "Cockpit devices, all emulated", "python bench/bench_devices.py --json bench/results/devices.json",
     devices),
    ("exo.json", "Exoskeleton read rate", "python bench/bench_exo.py --json bench/results/exo.json", exo),
    ("video.json", "FPV video", "python bench/bench_video.py --json bench/results/video.json", video),
    ("shared_world.json", "Physics of one and two robots", "python bench/bench_shared_world.py "
     "--json bench/results/shared_world.json", shared_world),
    ("loco_tick.json", "π_loco per control tick", "python bench/bench_loco_tick.py --policy CKPT "
     "--json bench/results/loco_tick.json", loco_tick),
    ("eval_loco_homie_deploy.json", "eval-loco of HOMIE's released checkpoint", "homie-robot eval-loco --policy "
     "deploy.onnx --episodes 50 --squat-sweep --json bench/results/eval_loco_homie_deploy.json "
     "--plot bench/results/eval_loco_homie_deploy.png", eval_loco),
    ("train_loco.json", "Training throughput", "python bench/bench_train_loco.py --json bench/results/train_loco.json",
     train_loco),
    ("auto.json", "π_auto training and inference", "python bench/bench_auto.py --json bench/results/auto.json", auto),
    ("policy_loop.json", "π_auto's 10 Hz loop, deployed", "python bench/bench_policy_loop.py --json "
     "bench/results/policy_loop.json", policy_loop),
    ("flood.json", "A flood of packets the robot must refuse", "python bench/bench_flood.py --json "
     "bench/results/flood.json", flood),
    ("linkemu.json", "Link emulator and link cuts", "sudo python bench/bench_linkemu.py --trials 50 --json "
     "bench/results/linkemu.json", linkemu),
    ("sigterm.json", "SIGTERM to exit under load", "python bench/bench_sigterm.py --json bench/results/sigterm.json",
     sigterm),
    ("sim_demo_loaded.json", "README command 1 on a loaded machine", "python bench/bench_sim_demo_loaded.py "
     "--repeat 5 --load 3 --json bench/results/sim_demo_loaded.json", sim_demo_loaded),
    ("startup.json", "Robot start-up", "python bench/bench_startup.py --repeat 5 --json bench/results/startup.json",
     startup),
    ("fpv_page.json", "The sim FPV on the operator page", "python bench/bench_fpv_page.py --json "
     "bench/results/fpv_page.json", fpv_page),
    ("arm_rate.json", "Arm targets at the physics rate", "python bench/bench_arm_rate.py --json "
     "bench/results/arm_rate.json", arm_rate),
    ("g1_dds.json", "The G1 over DDS", "python bench/bench_g1_dds.py --json bench/results/g1_dds.json", g1_dds),
    ("fleet_scale.json", "A fleet through one router", "python bench/bench_fleet_scale.py --json "
     "bench/results/fleet_scale.json --plot bench/results/fleet_scale.png", fleet_scale),
    ("handover_loaded.json", "The scripted handover on a loaded machine", "python bench/bench_handover_loaded.py "
     "--repeat 5 --load 3 --json bench/results/handover_loaded.json", handover_loaded),
    ("chaos.json", "Chaos soak", "python bench/bench_chaos.py --minutes 10 --json bench/results/chaos.json "
     "--plot bench/results/chaos.png", chaos),
]


def render(results: Path = RESULTS) -> str:
    loaded = {}
    for path in sorted(list(results.glob("*.json")) + list(results.glob("*/*.json"))):
        loaded[path.relative_to(results).as_posix()] = json.loads(path.read_text())
    machines = sorted({machine(d) for d in loaded.values() if d.get("machine")})
    out = ["# Benchmarks", "",
           "<!-- Generated by `python bench/make_docs.py` from bench/results/*.json; edit that script, not this page. -->",
           "",
           "Every figure below is read from the raw results in `bench/results/`, written by the benchmark named in "
           "each section; rerun one, then `python bench/make_docs.py`. The machine is shared, so single runs move "
           "by tens of µs.", ""]
    if len(machines) == 1:
        out += [f"Machine: {machines[0]}.", ""]
    for name, title, command, fn in SECTIONS:
        d = loaded.pop(name, None)
        if d is None:
            continue
        out += [f"## {title}", "", f"`{command}` -> `bench/results/{name}`", ""]
        if len(machines) > 1:
            out += [f"Machine: {machine(d)}.", ""]
        out += fn(d) + [""]
        if name in NOTES:
            out += [NOTES[name], ""]
    if loaded:
        out += ["## Other results", "", "Results without a table here yet:", ""]
        out += [f"- `bench/results/{name}`: {', '.join(sorted(d))}" for name, d in loaded.items()] + [""]
    return "\n".join(out).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", type=Path, default=RESULTS)
    p.add_argument("--out", type=Path, default=OUT)
    p.add_argument("--check", action="store_true", help="exit 1 if --out is not what the results give; write nothing")
    a = p.parse_args(argv)
    text = render(a.results)
    if a.check:
        current = a.out.read_text() if a.out.is_file() else ""
        if current != text:
            print(f"{a.out} is out of date: run python bench/make_docs.py", file=sys.stderr)
            return 1
        return 0
    a.out.write_text(text)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
