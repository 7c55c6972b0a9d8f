"""What every doc check prints at its end and how it exits."""


def report(failed, checked, what):
    """Prints each failure and the tally of `checked` `what`; 1 if any failed or none was checked
    (a check that finds nothing to check has stopped looking), else 0."""
    for f in failed:
        print("FAIL", f)
    print(f"{checked} {what} checked, {len(failed)} failed")
    if checked == 0:
        print(f"FAIL: no {what} found")
        return 1
    return 1 if failed else 0
