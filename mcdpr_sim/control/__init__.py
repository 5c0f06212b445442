"""Control: the tension distribution (closed form and QP) and the closed-loop controller
(platform PD wrench, base drive command)."""
