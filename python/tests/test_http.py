"""What the HTTP client sends and how it reads what comes back, against a small local stand-in
that records each request (a real serve never asks for a token on reads, so it cannot show
whether one is sent): the bearer header, error bodies, and the timeout."""

import http.server
import json
import threading
import unittest

from grainsweep import Client, GrainsweepError


class StandIn(http.server.BaseHTTPRequestHandler):
    seen = []
    release = threading.Event()

    def do_GET(self):
        StandIn.seen.append((self.path, self.headers.get("Authorization")))
        if self.path == "/api/campaigns":
            self.reply(200, "application/json", json.dumps({"campaigns": []}))
        elif self.path == "/api/campaigns/5/results?format=json":
            self.reply(503, "application/json", json.dumps({"error": "store busy"}))
        elif self.path == "/api/campaigns/6/results?format=json":
            self.reply(502, "text/html", "<html>bad gateway</html>")
        elif self.path == "/api/campaigns/7/fits":
            StandIn.release.wait(30)  # no answer until the test is over
            self.reply(200, "application/json", "[]")
        else:
            self.reply(404, "application/json", json.dumps({"error": "no such route"}))

    def reply(self, status, content_type, body):
        data = body.encode()
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        try:
            self.wfile.write(data)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the client that timed out is gone

    def log_message(self, *args):
        pass


class HttpClient(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), StandIn)
        cls.thread = threading.Thread(target=cls.server.serve_forever, daemon=True)
        cls.thread.start()
        cls.url = f"http://127.0.0.1:{cls.server.server_address[1]}/"

    @classmethod
    def tearDownClass(cls):
        StandIn.release.set()
        cls.server.shutdown()
        cls.server.server_close()
        cls.thread.join(30)

    def setUp(self):
        StandIn.seen.clear()

    def test_the_token_is_a_bearer_header_and_absent_without_one(self):
        self.assertEqual(len(Client(self.url, token="s3cret").campaigns()), 0)
        self.assertEqual(len(Client(self.url).campaigns()), 0)
        self.assertEqual(StandIn.seen, [("/api/campaigns", "Bearer s3cret"),
                                        ("/api/campaigns", None)])

    def test_an_error_carries_the_servers_message_and_status(self):
        with self.assertRaises(GrainsweepError) as caught:
            Client(self.url).results(5)
        self.assertEqual((caught.exception.message, caught.exception.status), ("store busy", 503))

    def test_an_error_body_that_is_not_json_is_quoted(self):
        with self.assertRaises(GrainsweepError) as caught:
            Client(self.url).results(6)
        self.assertEqual((caught.exception.message, caught.exception.status),
                         ("<html>bad gateway</html>", 502))

    def test_a_server_that_does_not_answer_times_out(self):
        with self.assertRaisesRegex(GrainsweepError, "no answer within 0.5 s"):
            Client(self.url, timeout=0.5).fits(7)

    def test_a_token_or_a_binary_given_to_the_wrong_kind_of_client_is_refused(self):
        with self.assertRaisesRegex(ValueError, "binary= is for a database file"):
            Client(self.url, binary="grainsweep")
        with self.assertRaisesRegex(ValueError, "token= is for a server URL"):
            Client("some.db", token="x", binary="/bin/true")


if __name__ == "__main__":
    unittest.main()
