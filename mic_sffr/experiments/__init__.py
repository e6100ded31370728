"""What runs many times: the campaign runner (campaign/) and its campaigns: make paper, make faults, make robots, make compare; the gallery."""
