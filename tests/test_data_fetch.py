"""fetch against a local HTTP server serving the real shared/data files (never the internet)."""

import hashlib
import io
import json
import threading
import zipfile
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlsplit

import pytest

pytest.importorskip("httpx")

from gridminer import data
from gridminer.data.fetching import FetchError, download


def _zip(name, payload):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(name, payload)
    return buf.getvalue()


class _Server:
    """ERCOT archive + blockchain.com charts look-alike with scripted faults."""

    def __init__(self, shared):
        self.docs = {
            "900001": ("rpt.00013091.0000000000000000.DAMASMCPC_2022.zip",
                       _zip("DAMASMCPC_2022.csv", (shared / "ercot/as_prices/DAMASMCPC_2022.csv").read_bytes())),
            "900002": ("rpt.00013091.0000000000000000.DAMASMCPC_2023.zip",
                       _zip("DAMASMCPC_2023.csv", (shared / "ercot/as_prices/DAMASMCPC_2023.csv").read_bytes())),
        }
        self.chart = (shared / "bitcoin/btc_difficulty_daily_2020_2025.csv").read_bytes()
        self.log = []  # (path, range header, status)
        self.requests = 0
        self.faults = {"truncate": {"900001"}, "503": {"900002"}}
        srv = self

        class H(BaseHTTPRequestHandler):
            def log_message(self, *a):
                pass

            def _send(self, body, ctype="application/octet-stream"):
                rng = self.headers.get("Range")
                start = int(rng.split("=")[1].split("-")[0]) if rng else 0
                code = 206 if rng else 200
                srv.log.append((self.path, rng, code))
                self.send_response(code)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(body) - start))
                if rng:
                    self.send_header("Content-Range", f"bytes {start}-{len(body) - 1}/{len(body)}")
                self.end_headers()
                return body[start:]

            def do_GET(self):
                srv.requests += 1
                u = urlsplit(self.path)
                q = parse_qs(u.query)
                if u.path == "/misapp/servlets/IceDocListJsonWS":
                    if q.get("reportTypeId") != ["13091"]:
                        self.send_error(404)
                        return
                    lst = [{"Document": {"DocID": k, "ConstructedName": n, "FriendlyName": n.split(".")[-2],
                                         "PublishDate": f"2024-01-0{i + 1}T00:00:00-06:00"}}
                           for i, (k, (n, _)) in enumerate(srv.docs.items())]
                    # the XML twin ERCOT also lists; requesting it would 404 here
                    lst.append({"Document": {"DocID": "999999", "ConstructedName": "rpt.00013091.DAMASMCPC_2022_xml.zip",
                                             "FriendlyName": "DAMASMCPC_2022_xml", "PublishDate": "2024-01-05T00:00:00-06:00"}})
                    self.wfile.write(self._send(json.dumps({"ListDocsByRptTypeRes": {"DocumentList": lst}}).encode(), "application/json"))
                elif u.path == "/misdownload/servlets/mirDownload":
                    doc = q["doclookupId"][0]
                    body = srv.docs[doc][1]
                    if doc in srv.faults["503"]:
                        srv.faults["503"].discard(doc)
                        srv.log.append((self.path, None, 503))
                        self.send_error(503)
                        return
                    out = self._send(body)
                    if doc in srv.faults["truncate"] and not self.headers.get("Range"):
                        srv.faults["truncate"].discard(doc)
                        self.wfile.write(out[: len(out) // 2])  # drop the connection half-way
                        self.wfile.flush()
                        self.close_connection = True
                        return
                    self.wfile.write(out)
                elif u.path == "/charts/difficulty":
                    self.wfile.write(self._send(srv.chart, "text/csv"))
                else:
                    self.send_error(404)

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), H)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.httpd.shutdown()
        self.httpd.server_close()


def test_fetch_ercot_with_resume_and_retry(tmp_path, shared_data):
    with _Server(shared_data) as srv:
        store = tmp_path / "store"
        rep = data.fetch("ercot_as_prices", "2022-01-01", "2024-01-01", store=store,
                         base_urls={"ercot": srv.url}, backoff=0.01)
        # doc 900001 was cut half-way, then resumed with a Range request (206)
        dl = [e for e in srv.log if "doclookupId=900001" in e[0]]
        assert dl[0][1] is None and dl[1][1].startswith("bytes=") and dl[1][2] == 206
        assert int(dl[1][1].split("=")[1].rstrip("-")) > 0
        # doc 900002 answered 503 once, then was retried
        assert [e[2] for e in srv.log if "doclookupId=900002" in e[0]] == [503, 200]
        for d in rep.downloads:
            assert d["sha256"] == hashlib.sha256(srv.docs[d["url"].rsplit("=", 1)[1]][1]).hexdigest()
        assert {i["series"] for i in rep.imported} == {"ercot_as_prices"} and len(rep.imported) == 2
        df = data.load("ercot_as_prices", "2022-01-01T06:00Z", "2023-01-01T06:00Z", store=store)
        assert round(df[df["product"] == "REGUP"]["price_usd_per_mw"].mean(), 2) == 21.67  # Table I
        # a second run reuses the verified downloads and is a no-op for the store
        n = len(srv.log)
        rep2 = data.fetch("ercot_as_prices", "2022-01-01", "2024-01-01", store=store, base_urls={"ercot": srv.url})
        assert not rep2.imported and len(rep2.unchanged) == 2
        assert all("IceDocList" in e[0] for e in srv.log[n:])  # only the listing was asked again


def test_blockchain_chart_json_form(tmp_path, shared_data):
    import pandas as pd

    rows = (shared_data / "bitcoin/btc_difficulty_daily_2020_2025.csv").read_text().splitlines()[1:]
    vals = [{"x": int(pd.Timestamp(d, tz="UTC").timestamp()), "y": float(v)} for d, v in (r.split(",") for r in rows)]
    p = tmp_path / "difficulty.json"
    p.write_text(json.dumps({"status": "ok", "name": "Difficulty", "unit": "", "period": "day", "values": vals}))
    store = tmp_path / "s"
    assert data.import_paths([p], store=store).imported[0]["series"] == "btc_difficulty"
    d = data.load("btc_difficulty", "2023-02-01", "2023-02-02", store=store)
    assert d["difficulty"].iloc[0] / 1e12 == pytest.approx(39.35, abs=0.005)


def test_fetch_blockchain_chart(tmp_path, shared_data):
    with _Server(shared_data) as srv:
        store = tmp_path / "store"
        rep = data.fetch("btc_difficulty", "2023-01-01", "2023-03-01", store=store, base_urls={"blockchain": srv.url})
        assert rep.imported[0]["series"] == "btc_difficulty"
        d = data.load("btc_difficulty", "2023-02-01", "2023-02-02", store=store)
        assert d["difficulty"].iloc[0] / 1e12 == pytest.approx(39.35, abs=0.005)


def test_download_resumes_an_existing_part_file(tmp_path, shared_data):
    import httpx

    with _Server(shared_data) as srv:
        body = srv.chart
        dest = tmp_path / "d.csv"
        (tmp_path / "d.csv.part").write_bytes(body[:1000])  # left by an interrupted earlier run
        with httpx.Client() as c:
            download(f"{srv.url}/charts/difficulty", dest, client=c)
        assert dest.read_bytes() == body
        assert srv.log[-1][1] == "bytes=1000-" and srv.log[-1][2] == 206
        assert (tmp_path / "d.csv.sha256").read_text().strip() == hashlib.sha256(body).hexdigest()


def test_http_404_is_not_retried(tmp_path, shared_data):
    import httpx

    with _Server(shared_data) as srv, httpx.Client() as c:
        with pytest.raises(FetchError, match="HTTP 404"):
            download(f"{srv.url}/nothing", tmp_path / "x", client=c, backoff=0.01)
        assert srv.requests == 1  # a client error is final: no retries


def test_offline_fails_fast_with_import_hint(tmp_path):
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now: connection refused
    with pytest.raises(FetchError, match=r"cannot connect .*gridminer data import"):
        data.fetch("btc_difficulty", "2023-01-01", "2023-02-01", store=tmp_path / "s",
                   base_urls={"blockchain": f"http://127.0.0.1:{port}"}, retries=5, backoff=30)
    with pytest.raises(FetchError, match=r"cannot reach nonexistent\.invalid.*gridminer data import"):
        data.fetch("ercot_as_prices", "2023-01-01", "2023-02-01", store=tmp_path / "s",
                   base_urls={"ercot": "http://nonexistent.invalid"}, retries=5, backoff=30)
    assert not (tmp_path / "s" / "CURRENT").exists()


def test_unfetchable_series_message(tmp_path):
    with pytest.raises(ValueError, match="ercot_regulation_deployed.*cannot be fetched.*gridminer data import"):
        data.fetch("ercot_regulation_deployed", "2023-01-01", "2023-02-01", store=tmp_path)


def test_offline_switch(tmp_path, monkeypatch):
    monkeypatch.setenv("GRIDMINER_OFFLINE", "1")
    with pytest.raises(FetchError, match="GRIDMINER_OFFLINE is set"):
        data.fetch("btc_price", "2023-01-01", "2023-02-01", store=tmp_path / "s")


def test_fetch_records_a_document_listed_twice_once(tmp_path, shared_data):
    with _Server(shared_data) as srv:
        srv.faults = {"truncate": set(), "503": set()}
        name, body = srv.docs["900001"]
        srv.docs["900003"] = (name.replace("DAMASMCPC_2022", "DAMASMCPC_2022_repost"), body)  # same bytes again
        store = tmp_path / "store"
        rep = data.fetch("ercot_as_prices", "2022-01-01", "2023-01-01", store=store, base_urls={"ercot": srv.url}, backoff=0.01)
        assert len(rep.downloads) == 2
        assert [i["source"].rsplit("!", 1)[-1] for i in rep.imported] == ["DAMASMCPC_2022.csv"]
        assert len(rep.unchanged) == 1
        assert len(data.status(store)["series"]["ercot_as_prices"]["sources"]) == 1


@pytest.mark.parametrize("start, end, msg", [("not-a-date", "2023-01-01", "start: expected a date/time"),
                                             ("2023-01-01", "2023-13-40", "end: expected a date/time")])
def test_fetch_bad_dates_name_the_argument(tmp_path, start, end, msg):
    with pytest.raises(ValueError, match=msg):
        data.fetch("btc_difficulty", start, end, store=tmp_path / "s", base_urls={"blockchain": "http://127.0.0.1:9"})
