"""One module per `hri` subcommand group; each exposes a typer ``app`` and imports heavy
libraries only inside its commands, so `hri --help` stays fast."""
