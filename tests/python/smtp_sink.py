"""A real SMTP server on loopback for the notification tests (analytics/tests/notify.rs).

    smtp_sink.py <messages.jsonl>

aiosmtpd's Controller listens on 127.0.0.1 at a free port; when it is ready the port is printed on stdout as
JSON ({"port": N}). Each message received is appended to <messages.jsonl> as one JSON line (envelope from and
to, subject, plain-text body) before the server answers 250, so a client that saw its message accepted finds
it in the file. Runs until its standard input closes.
"""

import email
import email.policy
import json
import socket
import sys

from aiosmtpd.controller import Controller


class Sink:
    def __init__(self, path):
        self.path = path

    async def handle_DATA(self, server, session, envelope):
        message = email.message_from_bytes(envelope.content, policy=email.policy.default)
        body = message.get_body(preferencelist=("plain",))
        record = {
            "from": envelope.mail_from,
            "to": list(envelope.rcpt_tos),
            "subject": str(message["subject"]),
            "body": body.get_content() if body is not None else None,
        }
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(json.dumps(record) + "\n")
            f.flush()
        return "250 OK"


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main():
    controller = Controller(Sink(sys.argv[1]), hostname="127.0.0.1", port=free_port())
    controller.start()
    print(json.dumps({"port": controller.port}), flush=True)
    try:
        sys.stdin.read()
    finally:
        controller.stop()


if __name__ == "__main__":
    main()
