"""Faults of the supervisor and the nodes (issue "The supervisor and the nodes under faults and bad input").

One test module per numbered item of the issue, named after what it checks; each reproduces the fault and checks
that no process of the stack is left afterwards (:func:`faults.stack.assert_none_left`).
"""
