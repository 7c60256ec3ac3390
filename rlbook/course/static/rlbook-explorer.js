// rlbook book sites: a slider over an explorer's frames, rendered at build time.
document.addEventListener("DOMContentLoaded", function () {
  document.querySelectorAll(".rlbook-explorer input[type=range]").forEach(function (input) {
    var box = input.closest(".rlbook-explorer");
    var frames = box.querySelectorAll(".rlbook-frame");
    var summaries = box.querySelectorAll(".rlbook-summary");
    var readout = box.querySelector(".rlbook-slider output");
    var values = input.dataset.values.split(" ");
    function show() {
      var k = Number(input.value);
      frames.forEach(function (f, i) { f.hidden = i !== k; });
      summaries.forEach(function (s, i) { s.hidden = i !== k; });
      readout.textContent = values[k];
    }
    input.addEventListener("input", show);
    show();
  });
});

// Printing (or saving as PDF) unfolds every folded block, the instructor's
// solutions included, and folds back afterwards what was folded.
(function () {
  var opened = [];
  window.addEventListener("beforeprint", function () {
    opened = Array.prototype.filter.call(document.querySelectorAll("details"), function (d) {
      return !d.open;
    });
    opened.forEach(function (d) { d.open = true; });
  });
  window.addEventListener("afterprint", function () {
    opened.forEach(function (d) { d.open = false; });
    opened = [];
  });
})();
