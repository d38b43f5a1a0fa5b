from berthcli.cli import main

main()
