#!/usr/bin/env python3
"""A lifecycle client on Cyclone DDS, as `ros2 lifecycle set` calls a managed node under
rmw_cyclonedds_cpp: requests on `rq/<node>/<service>Request`, replies on
`rr/<node>/<service>Reply`, each sample led by rmw_cyclonedds' request header (the client's
64-bit id and a 64-bit sequence number, echoed in the reply).

Drives the node through `steps` (get_state, then transitions by id) and prints one JSON line per
call: {"service": ..., "request": ..., "reply": ...}. Exits non-zero when a call is unanswered.

    lifecycle_client.py --domain 80 --node /inn3d_node --steps get,1,get,3,get,1
"""

import argparse
import json
import sys
import time
from dataclasses import dataclass

import cyclonedds.idl.types as t
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class State(IdlStruct, typename="lifecycle_msgs::msg::dds_::State_"):
    id: t.uint8
    label: str


@dataclass
class Transition(IdlStruct, typename="lifecycle_msgs::msg::dds_::Transition_"):
    id: t.uint8
    label: str


# rmw_cyclonedds_cpp's cdds_request_header_t (uint64 guid, int64 seq) leads every request and
# reply; the message's fields follow it in the same CDR stream.
@dataclass
class GetStateRequest(IdlStruct, typename="lifecycle_msgs::srv::dds_::GetState_Request_"):
    guid: t.uint64
    seq: t.int64
    structure_needs_at_least_one_member: t.uint8


@dataclass
class GetStateReply(IdlStruct, typename="lifecycle_msgs::srv::dds_::GetState_Response_"):
    guid: t.uint64
    seq: t.int64
    current_state: State


@dataclass
class ChangeStateRequest(IdlStruct, typename="lifecycle_msgs::srv::dds_::ChangeState_Request_"):
    guid: t.uint64
    seq: t.int64
    transition: Transition


@dataclass
class ChangeStateReply(IdlStruct, typename="lifecycle_msgs::srv::dds_::ChangeState_Response_"):
    guid: t.uint64
    seq: t.int64
    success: bool


CLIENT_ID = 0x1D3D_C11E_4700_0001


class Service:
    def __init__(self, dp, node, name, request, reply):
        qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))
        self.writer = DataWriter(dp, Topic(dp, f"rq{node}/{name}Request", request), qos)
        self.reader = DataReader(dp, Topic(dp, f"rr{node}/{name}Reply", reply), qos)
        self.request = request
        self.seq = 0

    def matched(self):
        return self.writer.get_matched_subscriptions() and self.reader.get_matched_publications()

    def call(self, timeout, **fields):
        self.seq += 1
        self.writer.write(self.request(guid=CLIENT_ID, seq=self.seq, **fields))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for reply in self.reader.take(N=10):
                if reply.guid == CLIENT_ID and reply.seq == self.seq:
                    return reply
            time.sleep(0.01)
        return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--node", required=True)
    ap.add_argument("--steps", required=True, help="comma-separated: get, or a transition id")
    ap.add_argument("--timeout", type=float, default=20.0)
    args = ap.parse_args()

    dp = DomainParticipant(args.domain)
    get = Service(dp, args.node, "get_state", GetStateRequest, GetStateReply)
    change = Service(dp, args.node, "change_state", ChangeStateRequest, ChangeStateReply)
    deadline = time.monotonic() + args.timeout
    while time.monotonic() < deadline and not (get.matched() and change.matched()):
        time.sleep(0.05)
    if not (get.matched() and change.matched()):
        print("lifecycle_client: the node's services never matched", file=sys.stderr)
        return 1
    time.sleep(0.3)  # volatile readers: let the matches settle on both sides

    for step in args.steps.split(","):
        if step == "get":
            reply = get.call(args.timeout, structure_needs_at_least_one_member=0)
            out = {"service": "get_state", "request": None,
                   "reply": reply and {"id": reply.current_state.id, "label": reply.current_state.label}}
        else:
            reply = change.call(args.timeout, transition=Transition(id=int(step), label=""))
            out = {"service": "change_state", "request": int(step), "reply": reply and {"success": reply.success}}
        print(json.dumps(out), flush=True)
        if reply is None:
            print(f"lifecycle_client: {out['service']} unanswered", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
