from fdi_cli.cli import main

main()
