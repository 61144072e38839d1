"""The verdict on one episode: response metrics (:mod:`.metrics`), limit-cycle detection
(:mod:`.oscillation`), each requirement's robustness value (:mod:`.requirements`), the
outcome that composes them (:mod:`.outcome`) and the run summary (:mod:`.summary`)."""
