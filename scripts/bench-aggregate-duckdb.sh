#!/usr/bin/env bash
# Side-by-side of the kernel-table reduction: granflow (`pipeline bench aggregate`) and DuckDB running the same
# reduction in SQL on the same synthetic collision_events Parquet file (issue #7).
#
# Usage: scripts/bench-aggregate-duckdb.sh [--events N] [--threads T]
#   N default 1e7, T default 0 (all cores). Environment: PIPELINE (the pipeline binary; default
#   ${CARGO_TARGET_DIR:-target}/debug/pipeline, build it first with `cargo build`), GRANFLOW_BENCH_DIR (event cache).
#
# DuckDB is installed from PyPI into target/bench-venv; without python3-venv, pip or the network the DuckDB part
# is skipped with a message (exit 0). The script checks that both agree on the collision count of every class pair
# and the impact count of every class (exactly), on C_ab and the impact frequency (relative 1e-12), on the mean
# bridge volume (relative 1e-9) and on the 21 impact-speed quantiles per pair and class (within granflow's
# histogram resolution, relative 0.5 %, against DuckDB's exact quantile_cont); it exits 1 on a disagreement.
set -euo pipefail
cd "$(dirname "$0")/.."

EVENTS=1e7
THREADS=0
while [[ $# -gt 0 ]]; do
    case "$1" in
        --events) EVENTS="$2"; shift 2 ;;
        --threads) THREADS="$2"; shift 2 ;;
        -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
        *) echo "unknown argument: $1" >&2; exit 2 ;;
    esac
done

TARGET="${CARGO_TARGET_DIR:-target}"
PIPELINE="${PIPELINE:-$TARGET/debug/pipeline}"
if [[ ! -x "$PIPELINE" ]]; then
    echo "no pipeline binary at $PIPELINE: run \`cargo build\` first (or set PIPELINE)" >&2
    exit 2
fi
OUT="target/bench-out/aggregate-$EVENTS"
mkdir -p "$OUT"

echo "== granflow"
"$PIPELINE" bench aggregate --events "$EVENTS" --threads "$THREADS" --dump "$OUT" | tee "$OUT/granflow.txt"
tail -n 1 "$OUT/granflow.txt" > "$OUT/granflow.json"

echo "== DuckDB"
VENV="target/bench-venv"
if [[ ! -x "$VENV/bin/python" ]]; then
    if ! python3 -m venv "$VENV" >/dev/null 2>&1; then
        echo "SKIPPED DuckDB comparison: python3 -m venv failed (install python3-venv)"
        exit 0
    fi
fi
if ! "$VENV/bin/python" -c "import duckdb" >/dev/null 2>&1; then
    if ! "$VENV/bin/pip" install --quiet duckdb >"$OUT/pip.log" 2>&1; then
        echo "SKIPPED DuckDB comparison: pip install duckdb failed (no network?), see $OUT/pip.log"
        exit 0
    fi
fi

"$VENV/bin/python" - "$OUT" "$THREADS" <<'PY'
import csv, json, math, os, sys, time
import duckdb

out, threads = sys.argv[1], int(sys.argv[2])
meta = json.load(open(os.path.join(out, "bench.json")))
gf = json.load(open(os.path.join(out, "granflow.json")))
ve, pe = meta["volume_edges_m3"], meta["porosity_edges"]
t0, t1 = meta["window_s"]
V, P, delta = meta["dem_volume_m3"], meta["particles_per_class"], meta["speed_bin_relative_width"]
T = t1 - t0
n_por = len(pe) - 1
n_cls = (len(ve) - 1) * n_por
FOUR_THIRDS_PI = 4.0 / 3.0 * math.pi


def cell(x, edges):
    # Number of interior edges <= x: the same rule as granflow's binning (last edge belongs to the last cell).
    return " + ".join(f"({x} >= {e!r})::INTEGER" for e in edges[1:-1]) or "0"


def side(s):
    v, e = f"v{s}", f"e{s}"
    inside = f"({v} >= {ve[0]!r} AND {v} <= {ve[-1]!r} AND {e} >= {pe[0]!r} AND {e} <= {pe[-1]!r})"
    return f"({cell(v, ve)}) * {n_por} + ({cell(e, pe)}) AS c{s}, {inside} AS in{s}"


ps = [k / 20 for k in range(21)]
qlist = "[" + ", ".join(repr(p) for p in ps) + "]"
sql = f"""
WITH ev AS (
  SELECT wall, v_n_first_m_s AS u, bridge_formed AS bridge, bridge_volume_m3 AS bv,
         {FOUR_THIRDS_PI!r} * radius_i_m * radius_i_m * radius_i_m * (1 - porosity_i) AS vi, porosity_i AS ei,
         {FOUR_THIRDS_PI!r} * radius_j_m * radius_j_m * radius_j_m * (1 - porosity_j) AS vj, porosity_j AS ej,
         isfinite(radius_i_m) AND isfinite(porosity_i) AND isfinite(v_n_first_m_s)
           AND (wall OR (isfinite(radius_j_m) AND isfinite(porosity_j))) AS finite
  FROM read_parquet('{meta["events_file"]}')
  WHERE t_first_s >= {t0!r} AND t_first_s < {t1!r}
),
cl AS (SELECT *, {side("i")}, {side("j")} FROM ev WHERE finite),
pairs AS (
  SELECT least(ci, cj) AS a, greatest(ci, cj) AS b, count(*) AS n,
         count(*) FILTER (WHERE bridge) AS bridges, avg(bv) FILTER (WHERE bridge) AS bv_mean,
         quantile_cont(u, {qlist}) AS q
  FROM cl WHERE NOT wall AND ini AND inj GROUP BY ALL
),
sides AS (
  SELECT ci AS c, u, wall FROM cl WHERE ini
  UNION ALL SELECT cj AS c, u, false AS wall FROM cl WHERE NOT wall AND inj
),
classes AS (
  SELECT c, count(*) AS n, count(*) FILTER (WHERE wall) AS n_wall, quantile_cont(u, {qlist}) AS q
  FROM sides GROUP BY c
)
SELECT 'pair' AS kind, a, b, n, bridges, bv_mean, q,
       n / (CASE WHEN a = b THEN {T!r} * {P!r} * {P!r} / (2 * {V!r}) ELSE {T!r} * {P!r} * {P!r} / {V!r} END) AS rate
FROM pairs
UNION ALL
SELECT 'class', c, c, n, n_wall, NULL, q, n / ({T!r} * {P!r}) FROM classes
"""
con = duckdb.connect()
if threads > 0:
    con.execute(f"SET threads = {threads}")
start = time.perf_counter()
rows = con.execute(sql).fetchall()
duck_s = time.perf_counter() - start
events = gf["events"]

# Compare with granflow's dump.
g_pairs = {(int(r["a"]), int(r["b"])): r for r in csv.DictReader(open(os.path.join(out, "pairs.csv")))}
g_classes = {int(r["class"]): r for r in csv.DictReader(open(os.path.join(out, "classes.csv")))}
qcols = [f"q{k:02}" for k in range(21)]
d_pairs = {(r[1], r[2]): r for r in rows if r[0] == "pair"}
d_classes = {r[1]: r for r in rows if r[0] == "class"}
problems, worst_q = [], 0.0


def close(a, b, rel):
    return abs(a - b) <= rel * max(abs(a), abs(b)) + 1e-300


def check_q(what, got, want):
    global worst_q
    for k, (g, w) in enumerate(zip(got, want)):
        err = abs(g - w)
        worst_q = max(worst_q, err / max(abs(w), 1e-6))
        if err > max(delta * max(abs(g), abs(w)), 1e-6) * (1 + 1e-9):
            problems.append(f"{what} q{k:02}: granflow {g!r}, duckdb {w!r}")


for key, g in g_pairs.items():
    d = d_pairs.get(key)
    n_d = d[3] if d else 0
    if int(g["count"]) != n_d:
        problems.append(f"pair {key}: count granflow {g['count']}, duckdb {n_d}")
        continue
    if d is None:
        continue
    if int(g["bridge_count"]) != d[4]:
        problems.append(f"pair {key}: bridges granflow {g['bridge_count']}, duckdb {d[4]}")
    if d[5] is not None and not close(float(g["bridge_volume_mean_m3"]), d[5], 1e-9):
        problems.append(f"pair {key}: bridge volume mean {g['bridge_volume_mean_m3']} vs {d[5]}")
    if not close(float(g["coeff_m3_s"]), d[7], 1e-12):
        problems.append(f"pair {key}: C_ab granflow {g['coeff_m3_s']}, duckdb {d[7]}")
    check_q(f"pair {key}", [float(g[c]) for c in qcols], d[6])
for c, g in g_classes.items():
    d = d_classes.get(c)
    n_d = d[3] if d else 0
    if int(g["impacts"]) != n_d:
        problems.append(f"class {c}: impacts granflow {g['impacts']}, duckdb {n_d}")
        continue
    if d is None:
        continue
    if int(g["wall_impacts"]) != d[4]:
        problems.append(f"class {c}: wall impacts granflow {g['wall_impacts']}, duckdb {d[4]}")
    if not close(float(g["impact_freq_per_s"]), d[7], 1e-12):
        problems.append(f"class {c}: impact frequency {g['impact_freq_per_s']} vs {d[7]}")
    check_q(f"class {c}", [float(g[q]) for q in qcols], d[6])
extra = set(d_pairs) - set(g_pairs)
if extra:
    problems.append(f"pairs only in duckdb: {sorted(extra)[:5]}")

print(f"DuckDB {duckdb.__version__}: {duck_s:.2f} s, {events / duck_s:.3e} events/s (threads: {threads or 'all'})")
print(f"granflow:      {gf['granflow_s']:.2f} s, {gf['granflow_events_per_s']:.3e} events/s ({gf['profile']} profile)")
print(f"baseline scan: {gf['baseline_s']:.2f} s, {gf['baseline_events_per_s']:.3e} events/s")
print(f"granflow / DuckDB wall time: {gf['granflow_s'] / duck_s:.2f}")
pairs_n = sum(int(g["count"]) for g in g_pairs.values())
print(f"agreement: {len(g_pairs)} pairs ({pairs_n} collisions), {len(g_classes)} classes; "
      f"worst relative quantile difference {worst_q:.2e} (tolerance {delta:.2e})")
print(json.dumps({"bench": "aggregate_duckdb", "events": events, "duckdb_version": duckdb.__version__,
                  "duckdb_s": duck_s, "duckdb_events_per_s": events / duck_s, "granflow_s": gf["granflow_s"],
                  "granflow_events_per_s": gf["granflow_events_per_s"], "ratio_granflow_to_duckdb":
                  gf["granflow_s"] / duck_s, "worst_quantile_rel_diff": worst_q, "problems": len(problems)}))
if problems:
    print(f"DISAGREEMENT ({len(problems)}):", *problems[:20], sep="\n  ")
    sys.exit(1)
print("counts per class pair and class agree exactly; quantiles within the stated resolution")
PY
