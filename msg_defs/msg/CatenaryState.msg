# Catenary -> anyone: the contact wire's uplift at a set of positions at one exchange step.
# Topics: /catenary/state (a decimated snapshot of the whole contact wire, for plotting) and
# /catenary/supports (every step, at the supports, i.e. the steady arms). All values SI.

# stamp: simulation time t_k; frame_id: "catenary"
std_msgs/Header header

# exchange step index k
uint64 step

# m, positions along the line, from the line's first anchor
float64[] position

# m, contact-wire uplift at those positions from its static design height (up positive)
float64[] uplift
