"""What the commands share: exit codes and the wrapper that maps errors to them
(:mod:`.exit_codes`), the common options (:mod:`.options`) and the pre-flight checks
(:mod:`.preflight`)."""
