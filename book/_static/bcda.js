// Click a figure to see it at the window's size; click again or press Escape to close.
document.addEventListener("click", (event) => {
  const img = event.target.closest("img.bcda-zoom");
  const open = document.querySelector("figure.bcda-zoomed");
  if (open) {
    open.classList.remove("bcda-zoomed");
    if (img && open.contains(img)) return;
  }
  if (img) img.closest("figure").classList.add("bcda-zoomed");
});
document.addEventListener("keydown", (event) => {
  if (event.key === "Escape") {
    document.querySelectorAll("figure.bcda-zoomed").forEach((f) => f.classList.remove("bcda-zoomed"));
  }
});
