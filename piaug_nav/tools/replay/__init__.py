"""``piaug replay``: a bag through the node graph (``run``) and its report (``report``)."""
