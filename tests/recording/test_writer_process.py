import signal
import time

from graspbo_optimizer.writer_process import start_writer


def test_the_writer_ignores_ctrl_c_from_its_start_and_ends_with_its_pipe() -> None:
    # Ctrl-C reaches the whole process group; a writer still importing Rerun must not die
    # of it (the run's last entries would be lost), only end when the pipe closes.
    writer = start_writer()
    try:
        time.sleep(0.1)  # inside its import of Rerun, which takes about half a second
        writer.send_signal(signal.SIGINT)
        time.sleep(0.2)
        assert writer.poll() is None, "the writer died of SIGINT"
        assert writer.stdin is not None
        writer.stdin.close()
        assert writer.wait(timeout=30) == 0
    finally:
        if writer.poll() is None:
            writer.kill()
            writer.wait()
