"""A webhook receiver on loopback that verifies Standard Webhooks signatures (analytics/tests/notify.rs).

    webhook_sink.py <requests.jsonl> <whsec_secret> [fail_first]

Listens on 127.0.0.1 at a free port and prints it on stdout as JSON ({"port": N}) when ready. Every POST is
checked with this file's own HMAC code, written from the specification (not the sender's): the key is the
base64 after "whsec_", the signed content "{webhook-id}.{webhook-timestamp}.{body}", HMAC-SHA256, base64,
compared in constant time with each "v1,<signature>" of webhook-signature; the timestamp must be within 5
minutes of this clock. The first <fail_first> requests are answered 500 (whatever their signature), then a
verified request 204 and an unverified one 401. Each request is appended to <requests.jsonl> (id,
timestamp, verified, the status answered, the JSON payload) before the answer. Runs until stdin closes.
"""

import base64
import hashlib
import hmac
import json
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

TOLERANCE_S = 300


def verify(secret, headers, body):
    """Whether the request's signature headers are valid for `body` under `secret`."""
    msg_id = headers.get("webhook-id")
    timestamp = headers.get("webhook-timestamp")
    signatures = headers.get("webhook-signature")
    if not (msg_id and timestamp and signatures and secret.startswith("whsec_")):
        return False
    try:
        if abs(time.time() - int(timestamp)) > TOLERANCE_S:
            return False
        key = base64.b64decode(secret[len("whsec_"):], validate=True)
    except ValueError:
        return False
    signed = f"{msg_id}.{timestamp}.".encode() + body
    expected = base64.b64encode(hmac.new(key, signed, hashlib.sha256).digest()).decode()
    for candidate in signatures.split(" "):
        version, _, value = candidate.partition(",")
        if version == "v1" and hmac.compare_digest(value, expected):
            return True
    return False


def handler(path, secret, fail_first):
    lock = threading.Lock()
    seen = [0]

    class Handler(BaseHTTPRequestHandler):
        def do_POST(self):
            body = self.rfile.read(int(self.headers.get("content-length", "0")))
            verified = verify(secret, self.headers, body)
            with lock:
                seen[0] += 1
                status = 500 if seen[0] <= fail_first else (204 if verified else 401)
                try:
                    payload = json.loads(body)
                except ValueError:
                    payload = None
                record = {
                    "id": self.headers.get("webhook-id"),
                    "timestamp": self.headers.get("webhook-timestamp"),
                    "verified": verified,
                    "status": status,
                    "payload": payload,
                }
                with open(path, "a", encoding="utf-8") as f:
                    f.write(json.dumps(record) + "\n")
            self.send_response(status)
            self.send_header("content-length", "0")
            self.end_headers()

        def log_message(self, format, *args):
            pass

    return Handler


def main():
    path, secret = sys.argv[1], sys.argv[2]
    fail_first = int(sys.argv[3]) if len(sys.argv) > 3 else 0
    server = ThreadingHTTPServer(("127.0.0.1", 0), handler(path, secret, fail_first))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    print(json.dumps({"port": server.server_address[1]}), flush=True)
    try:
        sys.stdin.read()
    finally:
        server.shutdown()


if __name__ == "__main__":
    main()
