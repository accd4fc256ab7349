"""The launcher's rclpy client (``engine.ros.CellClient``) against a real action server in another process."""

from __future__ import annotations

import subprocess
from pathlib import Path

# A minimal stage_interfaces/action/Move server: accepts every goal and succeeds at once with end_tick 7.
_SERVER = """
import rclpy
from rclpy.action import ActionServer
from stage_interfaces.action import Move
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("test_move_server")
rejections = node.create_publisher(String, "/trajectory_generator/goal_rejections", 10)  # the client waits for it
def execute(handle):
    handle.succeed()
    result = Move.Result()
    result.success, result.end_tick = True, 7
    return result
server = ActionServer(node, Move, "/trajectory_generator/move", execute)
print("SERVING", flush=True)
rclpy.spin(node)
"""

# The client: rclpy's ActionClient files a request's future only after sending it (rclpy#1123); a delay there,
# as a busy machine makes, lets a client that spins in another thread take the response first and drop it. The
# handle's send calls are wrapped to sleep 0.3 s after sending (the response arrives meanwhile).
_CLIENT = """
import time
import rclpy.action.client as action_client
from stage_cell.blocks.moves import MoveRequest
from stage_cell.engine.ros import CellClient

class SlowAfterSend:
    def __init__(self, handle):
        self._handle = handle
    def __getattr__(self, name):
        attr = getattr(self._handle, name)
        if name in ("send_goal_request", "send_result_request"):
            def sent(*args):
                number = attr(*args)
                time.sleep(0.3)
                return number
            return sent
        return attr

created = action_client.ActionClient.__init__
def slow_init(self, *args, **kwargs):
    created(self, *args, **kwargs)
    self._client_handle = SlowAfterSend(self._client_handle)
action_client.ActionClient.__init__ = slow_init

client = CellClient()
for i in range(3):
    result = client.move_action(MoveRequest(f"m{i}", ("X",), (0.0,), 0.1, 5, -1), timeout_s=10.0)
    print("RESULT", result.success, result.end_tick, flush=True)
client.close()
"""


def test_an_action_move_gets_its_answer_when_the_response_beats_the_filing_of_its_request(
    python: str, repo: Path, ros_env: dict[str, str],
) -> None:
    """Each goal and result request is sent from the client's spin thread, so its response, however quick,
    finds the request filed (sent from the caller's thread, the first goal times out: 'nothing within 10 s')."""
    server = subprocess.Popen([python, "-c", _SERVER], env=ros_env, stdout=subprocess.PIPE, text=True)
    try:
        assert server.stdout is not None and server.stdout.readline().strip() == "SERVING"
        client = subprocess.run([python, "-c", _CLIENT], env=ros_env, capture_output=True, text=True, timeout=120,
                                cwd=repo)
        assert client.returncode == 0, client.stdout + client.stderr
        assert client.stdout.split("\n")[:3] == ["RESULT True 7"] * 3, client.stdout + client.stderr
    finally:
        server.kill()
        server.wait()
