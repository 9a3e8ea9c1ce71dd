"""From plan to controller: generated C of the model, setpoints, closed-loop tracking."""
