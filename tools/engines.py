#!/usr/bin/env python3
"""A vpr map served by FAISS and by Milvus Lite, checked against `vpr query`.

Installs nothing. Needs `pip install faiss-cpu pymilvus milvus-lite numpy`
and a `vpr` binary (`cargo build --release`). With the Python package
installed (`pip install ./python`), the vectors come from
`vpr.Map.vectors()`, checked equal to the export's.

    tools/engines.py --map MAP.vprmap QUERY.png … [--vpr target/release/vpr]
                     [--json OUT.json] [--skip-milvus]

Steps:
1. `vpr export MAP --format npy` (timed: the export's wall time),
   `vpr vlad MAP QUERY…` (the query vectors in the map's space) and
   `vpr query MAP QUERY… --json --top 1` (vpr's own answers).
2. The references with descriptors (meta.json `empty` lists those without:
   vpr never returns them) go into each index, with their map index as id.
3. FAISS on one thread: `IndexFlatL2`, whose top-1 must be vpr's for every
   query, and `IndexHNSWFlat` (M = 32) at several `efSearch`, with recall@1
   against the exact index and ms per query (one query per call).
4. Milvus Lite through `pymilvus.MilvusClient` (a local file URI; a server's
   `http://host:19530` is the only change to go distributed): a collection
   of id, name and vector; a FLAT index whose top-1 must be vpr's, then
   IVF_FLAT at several `nprobe`, with recall@1 against FLAT.

Prints insert time, search ms per query and recall per index, and exits 1
if an exact index disagrees with vpr on any query. A near tie (two
references whose distances to a query differ by less than the float32
rounding of the engine's distance) is reported with both distances.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np


def run(cmd):
    t = time.perf_counter()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return out, time.perf_counter() - t


def per_query(search, queries):
    """Calls search(q) for each query row; returns (top-1 ids, ms per query)."""
    ids = []
    t = time.perf_counter()
    for q in queries:
        ids.append(search(q))
    return np.array(ids), (time.perf_counter() - t) * 1e3 / len(queries)


def agreement(name, ids, vpr_top, names, rows, ids_of_rows, queries):
    """Fraction of queries whose top-1 is vpr's; prints the disagreements."""
    same = 0
    for j, i in enumerate(ids):
        if names[i] == vpr_top[j]:
            same += 1
            continue
        want = names.index(vpr_top[j])
        d = lambda r: float(np.sum((rows[np.searchsorted(ids_of_rows, r)] - queries[j]) ** 2))
        print(f"  {name}: query {j}: {names[i]} ({d(i):.9g}) vs vpr {vpr_top[j]} ({d(want):.9g})")
    return same / len(ids)


def faiss_bench(rows, ids, queries, report):
    import faiss

    faiss.omp_set_num_threads(1)
    d = rows.shape[1]
    flat = faiss.IndexIDMap(faiss.IndexFlatL2(d))
    t = time.perf_counter()
    flat.add_with_ids(rows, ids)
    insert = time.perf_counter() - t
    exact, ms = per_query(lambda q: int(flat.search(q[None, :], 1)[1][0, 0]), queries)
    report["faiss_flat"] = {"insert_s": insert, "ms_per_query": ms}
    for m, ef_construction in [(32, 200)]:
        hnsw = faiss.IndexHNSWFlat(d, m)
        hnsw.hnsw.efConstruction = ef_construction
        t = time.perf_counter()
        hnsw.add(rows)
        insert = time.perf_counter() - t
        for ef in [16, 32, 64, 128]:
            hnsw.hnsw.efSearch = ef
            got, ms = per_query(lambda q: int(ids[hnsw.search(q[None, :], 1)[1][0, 0]]), queries)
            report[f"faiss_hnsw_m{m}_ef{ef}"] = {
                "insert_s": insert,
                "ms_per_query": ms,
                "recall_at_1_vs_exact": float(np.mean(got == exact)),
            }
    return exact


def milvus_bench(rows, ids, names, queries, report, db):
    from pymilvus import DataType, MilvusClient

    client = MilvusClient(db)  # a server: MilvusClient("http://host:19530")
    col = "vpr_map"
    if client.has_collection(col):
        client.drop_collection(col)
    schema = MilvusClient.create_schema(auto_id=False)
    schema.add_field("id", DataType.INT64, is_primary=True)
    schema.add_field("name", DataType.VARCHAR, max_length=512)
    schema.add_field("vector", DataType.FLOAT_VECTOR, dim=rows.shape[1])
    client.create_collection(col, schema=schema)
    t = time.perf_counter()
    batch = max(1, (32 << 20) // (4 * rows.shape[1]))
    for s in range(0, len(ids), batch):
        client.insert(
            col,
            [
                {"id": int(i), "name": names[int(i)], "vector": r.tolist()}
                for i, r in zip(ids[s : s + batch], rows[s : s + batch])
            ],
        )
    client.flush(col)
    insert = time.perf_counter() - t

    def index(kind, params):
        client.release_collection(col)
        for existing in client.list_indexes(col):
            client.drop_index(col, existing)
        p = client.prepare_index_params()
        p.add_index("vector", index_type=kind, metric_type="L2", params=params)
        t = time.perf_counter()
        client.create_index(col, p)
        client.load_collection(col)
        return time.perf_counter() - t

    def search(params):
        return lambda q: int(
            client.search(col, [q.tolist()], limit=1, search_params={"params": params})[0][0]["id"]
        )

    build = index("FLAT", {})
    exact, ms = per_query(search({}), queries)
    report["milvus_flat"] = {"insert_s": insert, "index_s": build, "ms_per_query": ms}
    nlist = max(1, int(np.sqrt(len(ids))))
    build = index("IVF_FLAT", {"nlist": nlist})
    for nprobe in [8, 16, 32, 64]:
        got, ms = per_query(search({"nprobe": nprobe}), queries)
        report[f"milvus_ivf_flat_nlist{nlist}_nprobe{nprobe}"] = {
            "index_s": build,
            "ms_per_query": ms,
            "recall_at_1_vs_exact": float(np.mean(got == exact)),
        }
    client.close()
    return exact


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--map", required=True)
    ap.add_argument("queries", nargs="+")
    ap.add_argument("--vpr", default="target/release/vpr")
    ap.add_argument("--json", help="also write the report here")
    ap.add_argument("--skip-milvus", action="store_true")
    a = ap.parse_args()

    report = {"map": a.map, "queries": len(a.queries)}
    with tempfile.TemporaryDirectory() as tmp:
        out, report["export_s"] = run([a.vpr, "export", a.map, "--format", "npy", "--out", tmp])
        print(out.strip())
        qfile = os.path.join(tmp, "queries.npy")
        run([a.vpr, "vlad", a.map, *a.queries, "--out", qfile])
        answers, _ = run([a.vpr, "query", a.map, *a.queries, "--json", "--top", "1"])
        vpr_top = [q["ranked"][0]["name"] for q in json.loads(answers)]
        meta = json.load(open(os.path.join(tmp, "meta.json")))
        names = open(os.path.join(tmp, "names.txt")).read().splitlines()
        vectors = np.load(os.path.join(tmp, "vectors.npy"))
        try:
            import vpr  # the Python package (python/), when installed
        except ImportError:
            vpr = None
        if vpr is not None:
            # The map's vectors straight from the package, no file: they must be the export's.
            direct = vpr.Map.load(a.map).vectors()
            if not np.array_equal(direct, vectors):
                sys.exit("vpr.Map.vectors() differs from the export's vectors.npy")
            vectors = direct
            print("vectors from vpr.Map.vectors(), equal to the export's vectors.npy")
        queries = np.ascontiguousarray(np.load(qfile), dtype=np.float32)
        keep = np.setdiff1d(np.arange(len(names)), np.array(meta["empty"], dtype=np.int64))
        rows = np.ascontiguousarray(vectors[keep], dtype=np.float32)
        ids = keep.astype(np.int64)
        report.update(
            references=len(names), indexed=len(ids), dim=int(meta["dim"]), compact=meta["compact"]
        )

        exact = faiss_bench(rows, ids, queries, report)
        report["faiss_flat"]["top1_same_as_vpr"] = agreement(
            "FAISS Flat", exact, vpr_top, names, rows, ids, queries
        )
        if not a.skip_milvus:
            if meta["dim"] > 32768:
                print(f"Milvus: skipped, {meta['dim']} dimensions exceed its cap of 32768")
            else:
                exact = milvus_bench(rows, ids, names, queries, report, os.path.join(tmp, "m.db"))
                report["milvus_flat"]["top1_same_as_vpr"] = agreement(
                    "Milvus FLAT", exact, vpr_top, names, rows, ids, queries
                )

    print(
        f"{report['references']} references ({report['indexed']} indexed), {report['dim']} dims, "
        f"compact {report['compact']}, {report['queries']} queries; export {report['export_s']:.2f} s"
    )
    print(f"{'index':<38} {'build s':>9} {'ms/query':>9} {'top-1 = vpr':>12} {'recall@1':>9}")
    for k, v in report.items():
        if isinstance(v, dict):
            same = v.get("top1_same_as_vpr")
            rec = v.get("recall_at_1_vs_exact")
            ins = v.get("insert_s", v.get("index_s"))
            print(
                f"{k:<38} {ins if ins is not None else float('nan'):>9.3f} {v['ms_per_query']:>9.3f} "
                f"{'' if same is None else f'{same:.3f}':>12} {'' if rec is None else f'{rec:.3f}':>9}"
            )
    if a.json:
        json.dump(report, open(a.json, "w"), indent=1)
    exact_ok = all(
        v.get("top1_same_as_vpr", 1.0) == 1.0 for v in report.values() if isinstance(v, dict)
    )
    sys.exit(0 if exact_ok else 1)


if __name__ == "__main__":
    main()
