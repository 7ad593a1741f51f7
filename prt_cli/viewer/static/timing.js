// The cost of each part of a frame, for the page's status line, measured without stalling the
// pipeline: GPU time by EXT_disjoint_timer_query_webgl2 where the browser offers it, otherwise
// the wall time at which a fence behind each part signalled (polled: ~1 ms resolution, and it
// includes waiting for the parts before it on the GPU). Results arrive a frame or more later:
// poll() collects them.

export class PassTimer {
  constructor(gl) {
    this.gl = gl;
    this.ext = gl.getExtension("EXT_disjoint_timer_query_webgl2");
    this.method = this.ext ? "GPU timer" : "fences";
    this.pending = [];
    this.current = null;
    this.ms = {};            // the last result of each part, milliseconds
  }

  begin(name) {
    const gl = this.gl;
    if (this.ext) {
      const query = gl.createQuery();
      gl.beginQuery(this.ext.TIME_ELAPSED_EXT, query);
      this.current = { name, query };
    } else {
      this.current = { name, issued: performance.now() };
    }
  }

  /** End the part begun last; `keep` false drops its result (it did no work this frame). */
  end(keep = true) {
    const gl = this.gl, c = this.current;
    if (!c) return;
    this.current = null;
    if (this.ext) {
      gl.endQuery(this.ext.TIME_ELAPSED_EXT);
      if (keep) this.pending.push(c);
      else gl.deleteQuery(c.query);
    } else if (keep) {
      c.sync = gl.fenceSync(gl.SYNC_GPU_COMMANDS_COMPLETE, 0);
      gl.flush();
      this.pending.push(c);
    }
  }

  /** Collect what has arrived; true when nothing is pending any more. */
  poll() {
    const gl = this.gl, now = performance.now();
    const disjoint = this.ext && gl.getParameter(this.ext.GPU_DISJOINT_EXT);
    let previous = 0;
    this.pending = this.pending.filter((c) => {
      if (this.ext) {
        if (!gl.getQueryParameter(c.query, gl.QUERY_RESULT_AVAILABLE)) return true;
        if (!disjoint) this.ms[c.name] = gl.getQueryParameter(c.query, gl.QUERY_RESULT) / 1e6;
        gl.deleteQuery(c.query);
        return false;
      }
      const r = gl.clientWaitSync(c.sync, 0, 0);
      if (r === gl.TIMEOUT_EXPIRED) return true;
      this.ms[c.name] = Math.max(0, now - Math.max(c.issued, previous));
      previous = now;
      gl.deleteSync(c.sync);
      return false;
    });
    return this.pending.length === 0;
  }
}
