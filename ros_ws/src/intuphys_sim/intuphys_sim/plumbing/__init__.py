"""The ROS plumbing every node of the graph shares, the simulator's and the agent's alike.

params (ROS parameters declared once), qos (each topic's profile), validation (what a subscriber
takes from an open topic), health (/diagnostics: rejections, rates, state), readers (publishers that
wait for their readers), ids (a simulator's next interaction id on disk), envs (environments and
their namespaces), conversions (messages to arrays and back) and node_utils (running nodes, clean
shutdown). The learning core never imports these; the nodes are thin adapters over both.
"""
