from mhhtof.cli import main

main()
