"""The main-job demo runs and shows what it claims: the ideal plant tracks, the others drift."""

import gimbal_gym.demo as demo


def test_demo_rows_and_table(capsys):
    rows = demo.run(duration=0.5, freqs=[1.0])
    by = {(r["plant"], r["model"]): r for r in rows}
    ideal = by[("ideal model", "consistent")]
    assert ideal["max_err_az_deg"] < 1e-3 and ideal["max_err_el_deg"] < 1e-3
    assert by[("Table B.III inertias", "consistent")]["max_err_el_deg"] > 10 * ideal["max_err_el_deg"]
    assert (
        by[("Table B.III, rolling base", "paper")]["max_err_el_deg"]
        > by[("Table B.III, rolling base", "consistent")]["max_err_el_deg"]
    )
    assert demo.main(["--duration", "0.2", "--freqs", "2"]) == 0
    out = capsys.readouterr().out
    assert "| plant |" in out and "2°@2 Hz" not in out and "5°@2 Hz" in out
