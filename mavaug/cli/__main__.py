"""``python -m mavaug.cli``: the same as the ``mavaug`` program."""

from mavaug.cli import main

if __name__ == "__main__":
    main(prog_name="mavaug")  # as the console script, also under python -m
