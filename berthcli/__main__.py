from berthcli.entry import run

run()
